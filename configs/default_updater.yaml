# Issue 23: the learned local update of the 1/8 flow (model.updater: local, doduo.models.updater) on top of the
# shipped network, which stays frozen (model.train_only): only updater.* is trained, on synthetic pairs with exact
# flow (run E's motion mixture, rendered from the training photos only). The updater starts as the identity, so
# step 0 is the shipped network. The rule: docs/training.md, "A learned local update" (written before the run).
# Run:  doduo train run configs/default_updater.yaml   (add --resume to continue after a stop; init: the shipped
#       file as of the commit that adds this config, sha256 1eaa25df...)
base: default_mixed_e.yaml
model:
  init: src/doduo/weights/doduo_dinov2s14.safetensors
  updater: local
  train_only: [updater.]
synthetic:
  ratio: 1.0
seed: 97531
optim:
  steps: 3000
  lr: 4.0e-4
  warmup_steps: 100
threads: 2
checkpoint_every: 100
snapshot_every: 500
out_dir: runs/default_updater
