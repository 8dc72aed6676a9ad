# Stage 4, run D: the shipped default of commit b0627a8 (run C, sha256 ddcb5c47..., 7050 steps) plus the learned
# convex upsampler of the 1/8 flow (issue 12, item 7; doduo.models.upsampler). The upsampler starts as exactly
# the bilinear upsampling run C was trained with; everything is trained. The fixed selection rule
# (docs/training.md, "Model selection") chooses among its snapshots and the model it started from.
# Run:  doduo train run configs/default_mixed_d.yaml   (init: the shipped file as of b0627a8; once replaced:
#       git show b0627a8:src/doduo/weights/doduo_dinov2s14.safetensors > init.safetensors and point init there)
base: default_mixed.yaml
model:
  init: src/doduo/weights/doduo_dinov2s14.safetensors
  upsampler: convex
seed: 45678
optim:
  steps: 1500
  lr: 1.0e-4
  warmup_steps: 50
snapshot_every: 250
out_dir: runs/default_mixed_d
