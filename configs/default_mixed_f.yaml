# Stage 4, run F: continues run E's step-1000 snapshot (the default network of commit 1d19225, sha256 1eaa25df...,
# 9550 steps) with a new seed and a fresh warm-up + cosine. The default model now ships refined by DIS, so the
# fixed selection rule scores run F's files and the incumbent as they would ship: `doduo train validate --refine dis`
# (docs/training.md, "Model selection").
# Run:  doduo train run configs/default_mixed_f.yaml model.init=runs/init_e.safetensors
#       (runs/init_e.safetensors: git show 1d19225:src/doduo/weights/doduo_dinov2s14.safetensors)
base: default_mixed_e.yaml
model:
  init: runs/init_e.safetensors
seed: 67890
optim:
  steps: 1200
  lr: 1.0e-4
  warmup_steps: 50
snapshot_every: 200
out_dir: runs/default_mixed_f
