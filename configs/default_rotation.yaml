# Issue 23, item 2: the shipped default (run E's step 1000, sha256 1eaa25df...) trained on
# the motion users meet: the whole frame turned up to 90 degrees either way, independently moving layers up to
# 180 degrees, zoom x0.5-2, stronger perspective; everything else as run E. The fixed selection rule
# (docs/training.md, "Model selection", and the rotated selection set of "Test-time rotations") decides.
# Run:  doduo train run configs/default_rotation.yaml   (add --resume to continue after a stop)
base: default_mixed_e.yaml
synthetic:
  max_rotation: 90.0
  layer_rotation: 180.0
  scale: [0.5, 2.0]
  perspective: 0.1
seed: 67890
optim:
  steps: 1500
  lr: 1.0e-4
  warmup_steps: 50
snapshot_every: 500
out_dir: runs/default_rotation
