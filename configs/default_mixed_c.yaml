# Stage 3, run C: continues the default model of commit 7d73766 (src/doduo/weights/doduo_dinov2s14.safetensors,
# sha256 076a81fc..., 5300 steps) with a new seed, a fresh warm-up + cosine, the photo split that holds out
# colour variants of a design together, and one foreground layer per drawn photo. The selection rule
# (docs/training.md, "Model selection") chooses among its snapshots and the model it started from.
# Run:  doduo train run configs/default_mixed_c.yaml   (init is the shipped file as of 7d73766; after it is replaced:
#       git show 7d73766:src/doduo/weights/doduo_dinov2s14.safetensors > init.safetensors and point init there)
base: default_mixed.yaml
model:
  init: src/doduo/weights/doduo_dinov2s14.safetensors
seed: 34567
optim:
  steps: 1750   # started as 2500; shortened at step ~830 (resume) when two shared cores made steps 2.5x slower
  lr: 1.0e-4
  warmup_steps: 50
snapshot_every: 250
out_dir: runs/default_mixed_c
