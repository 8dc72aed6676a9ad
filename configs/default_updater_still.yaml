# Issue 23: the surface-balanced updater (configs/default_updater_balanced_full.yaml's final weights) continued with
# half of the synthetic pairs' motion shrunk towards zero (synthetic.small_motion: 0.5, from 0.2). Every updater run
# so far made the network alone worse near zero motion, on the model card's sanity checks (an identical pair's mean
# flow 1.51 px for the shipped network, 1.71 after the first updater run, 1.92 for this init, 2.05-2.09 after the
# second continuation; an 8-px shift within 1 px on 45 % -> 28 / 24 / 17-20 % of the pixels), and the second
# continuation's selected snapshot failed those checks. Same loss (loss.surface_balance: 1.0); the shipped network
# stays frozen, only updater.* trains.
# The rule: docs/training.md, "The local update near zero motion" (written before this run started).
# Run:  doduo train run configs/default_updater_still.yaml   (add --resume to continue after a stop). Init:
#       runs/default_updater_balanced_full/model.safetensors (sha256 a3ab05fc...), made by
#       configs/default_updater_balanced_full.yaml.
base: default_updater_balanced_full.yaml
model:
  init: runs/default_updater_balanced_full/model.safetensors
synthetic:
  small_motion: 0.5
seed: 1357
optim:
  steps: 1000
  lr: 1.5e-4
  warmup_steps: 50
out_dir: runs/default_updater_still
