# The control of configs/default_distill_only.yaml: the same run (same seed, init and batches) without the
# distillation term, so the comparison isolates it.
# Run:  doduo train run configs/default_distill_control.yaml   (add --resume to continue after a stop; init: the
#       shipped file as of 6e6e2b3; once replaced, git show 6e6e2b3:src/doduo/weights/doduo_dinov2s14.safetensors)
base: default_mixed_e.yaml
synthetic:
  ratio: 0.5
loss:  # the control: no distillation
  distill: 0.0
seed: 24680
optim:
  steps: 600
  lr: 1.0e-4
  warmup_steps: 50
snapshot_every: 300
out_dir: runs/default_distill_control
