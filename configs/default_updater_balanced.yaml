# Issue 23: the learned local update (configs/default_updater.yaml) continued with a flow loss that gives each surface
# of a synthetic pair a share of its own (loss.surface_balance: 0.5, doduo.train.losses.surface_weights), and half of
# the synthetic pairs with small layers moving far: its 3000-step run, and the run with small-layer pairs alone
# (configs/default_updater_small.yaml), moved small objects towards the background, whose pixels dominate a plain mean.
# The shipped network stays frozen; only updater.* trains.
# The rule: docs/training.md, "The local update with a surface-balanced loss" (written before this run started).
# Run:  doduo train run configs/default_updater_balanced.yaml   (add --resume to continue after a stop). Init: the
#       final weights of configs/default_updater.yaml (runs/default_updater/model.safetensors, sha256 66dea18c...).
base: default_updater.yaml
model:
  init: runs/default_updater/model.safetensors
synthetic:
  small_layers: 0.5
loss:
  surface_balance: 0.5
seed: 8642
optim:
  steps: 1000
  lr: 2.0e-4
  warmup_steps: 50
out_dir: runs/default_updater_balanced
