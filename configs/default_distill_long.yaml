# Issue 23, item 2: the long distillation run (docs/training.md, "A long distillation run"; its rule written
# before the run started): the shipped network (sha256 1eaa25df...) continued 2000 steps on run E's ordinary
# motion with half of the batches real video pairs, on which it also learns the refined hybrid's
# forward-backward-consistent flow (loss.distill), with a fresh warm-up + cosine and a new seed.
# Run:  doduo train run configs/default_distill_long.yaml   (add --resume to continue after a stop; init and teacher:
#       the shipped file as of 97f1b5d; once replaced, git show 97f1b5d:src/doduo/weights/doduo_dinov2s14.safetensors)
base: default_mixed_e.yaml
synthetic:
  ratio: 0.5
loss:
  distill: 1.0
seed: 13579
optim:
  steps: 2000
  lr: 1.0e-4
  warmup_steps: 50
snapshot_every: 500
out_dir: runs/default_distill_long
