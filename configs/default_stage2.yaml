# Stage 2 of the project's default model: continue from stage 1 (configs/default.yaml, 800 steps)
# with a fresh warm-up + cosine, and the exact warp normalization (legacy_warp: false) so that the
# 1/8-grid feature-metric loss carries no half-cell bias (see docs/training.md).
# Run:  doduo train run configs/default_stage2.yaml      (after stage 1 wrote runs/default/model.safetensors)
base: default.yaml
model:
  init: runs/default/model.safetensors
loss:
  legacy_warp: false
optim:
  steps: 1000
  lr: 1.0e-4
  warmup_steps: 50
out_dir: runs/default_stage2
