# Issue 23, item 2, second round: the wide-motion run's final weights (configs/default_rotation.yaml, sha256
# b8a6b883...) continued with half of the synthetic pairs back at the ordinary rotation, zoom and perspective
# (synthetic.ordinary_motion), so the network alone keeps its precision on ordinary motion. The rule:
# docs/training.md, "Wide motion, mixed with ordinary motion" (written before this run started).
# Run:  doduo train run configs/default_rotation_mixed.yaml   (add --resume to continue after a stop)
base: default_rotation.yaml
model:
  init: benchmarks/training/default_rotation/candidate_step1500.safetensors
synthetic:
  ordinary_motion: 0.5
seed: 78901
optim:
  steps: 800
snapshot_every: 400
out_dir: runs/default_rotation_mixed
