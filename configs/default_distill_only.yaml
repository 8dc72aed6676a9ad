# Issue 23, item 2: label-free self-training on real video, isolated: the shipped network (run E's step 1000,
# sha256 1eaa25df...) continued on run E's ordinary motion with half of the batches real video pairs, on which it
# also learns the refined hybrid's forward-backward-consistent flow (loss.distill). Its control,
# configs/default_distill_control.yaml, is the same run without that term (same seed, same batches).
# Run:  doduo train run configs/default_distill_only.yaml   (add --resume to continue after a stop; init and teacher:
#       the shipped file as of 6e6e2b3; once replaced, git show 6e6e2b3:src/doduo/weights/doduo_dinov2s14.safetensors)
base: default_mixed_e.yaml
synthetic:
  ratio: 0.5
loss:
  distill: 1.0
seed: 24680
optim:
  steps: 600
  lr: 1.0e-4
  warmup_steps: 50
snapshot_every: 300
out_dir: runs/default_distill_only
