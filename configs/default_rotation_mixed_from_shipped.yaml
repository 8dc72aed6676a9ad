# Issue 23, item 2, second round: the shipped network (run E's step 1000, sha256 1eaa25df...) trained on the
# wide motion of configs/default_rotation.yaml with half of the synthetic pairs at the ordinary rotation, zoom and
# perspective (synthetic.ordinary_motion). The rule: docs/training.md, "Wide motion, mixed with ordinary motion".
# Run:  doduo train run configs/default_rotation_mixed_from_shipped.yaml   (add --resume to continue after a stop; init:
#       the shipped file as of 6e6e2b3; once replaced, git show 6e6e2b3:src/doduo/weights/doduo_dinov2s14.safetensors)
base: default_rotation.yaml
synthetic:
  ordinary_motion: 0.5
seed: 89012
optim:
  steps: 1200
snapshot_every: 400
out_dir: runs/default_rotation_mixed_from_shipped
