# Issue 23: configs/default_updater_balanced_full.yaml continued for 1500 more steps (it was still improving at its
# end: as shipped 8.745 -> 8.711 px on the selection set, the network alone 15.576 -> 15.494, small objects
# 57.07 -> 52.15 between its step 500 and its final weights). Same data and loss (loss.surface_balance: 1.0); the
# shipped network stays frozen, only updater.* trains.
# The rule: docs/training.md, "The local update with a surface-balanced loss", its second continuation (written
# before this run started).
# Run:  doduo train run configs/default_updater_balanced_long.yaml   (add --resume to continue after a stop). Init:
#       runs/default_updater_balanced_full/model.safetensors (sha256 a3ab05fc...), made by
#       configs/default_updater_balanced_full.yaml.
base: default_updater_balanced_full.yaml
model:
  init: runs/default_updater_balanced_full/model.safetensors
seed: 2468
optim:
  steps: 1500
  lr: 1.5e-4
  warmup_steps: 50
out_dir: runs/default_updater_balanced_long
