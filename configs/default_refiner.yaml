# Issue 23: the learned local refinement of the 1/8 flow (model.refiner: local, doduo.models.refiner) on top of the
# shipped network, which stays frozen (model.train_only): only refiner.* is trained, on synthetic pairs with exact
# flow (run E's motion mixture, rendered from the training photos only). The refiner starts as the identity, so
# step 0 is the shipped network. The rule: docs/training.md, "A learned local refinement" (written before the run).
# Run:  doduo train run configs/default_refiner.yaml   (add --resume to continue after a stop; init: the shipped
#       file as of the commit that adds this config, sha256 1eaa25df...)
base: default_mixed_e.yaml
model:
  init: src/doduo/weights/doduo_dinov2s14.safetensors
  refiner: local
  train_only: [refiner.]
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
out_dir: runs/default_refiner
