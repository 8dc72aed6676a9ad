# Issue 23, item 2, label-free self-training on real video: the wide motion of configs/default_rotation_mixed_from_shipped.yaml
# (half of the synthetic pairs ordinary), half of the batches real video pairs, on which the network also learns the
# refined hybrid's forward-backward-consistent flow (loss.distill; the teacher: the shipped network refined by DIS,
# frozen). The rule: docs/training.md, "Wide motion, mixed with ordinary motion" (written before this run started).
# Run:  doduo train run configs/default_distill.yaml   (add --resume to continue after a stop; init and teacher: the
#       shipped file as of 6e6e2b3; once replaced, git show 6e6e2b3:src/doduo/weights/doduo_dinov2s14.safetensors)
base: default_rotation_mixed_from_shipped.yaml
synthetic:
  ratio: 0.5
loss:
  distill: 1.0
seed: 90123
optim:
  steps: 1000
snapshot_every: 500
out_dir: runs/default_distill
