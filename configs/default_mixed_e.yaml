# Stage 4, run E: continues run D (the default of commit 7e7f430, sha256 fb6b945c..., 8550 steps, convex upsampler)
# with a new seed and a fresh warm-up + cosine. The fixed selection rule (docs/training.md, "Model selection")
# chooses among its snapshots and the model it started from.
# Run:  doduo train run configs/default_mixed_e.yaml   (init: the shipped file as of 7e7f430; once replaced:
#       git show 7e7f430:src/doduo/weights/doduo_dinov2s14.safetensors > init.safetensors and point init there)
base: default_mixed_d.yaml
model:
  init: src/doduo/weights/doduo_dinov2s14.safetensors
seed: 56789
optim:
  steps: 1200
  lr: 1.0e-4
  warmup_steps: 50
snapshot_every: 200
out_dir: runs/default_mixed_e
