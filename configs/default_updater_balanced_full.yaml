# Issue 23: configs/default_updater_balanced.yaml continued with every surface given an equal share of the flow loss
# (loss.surface_balance: 1.0): at 0.5 the small-object EPE as shipped came down from 56.7 to 52.7 px in 1000 steps,
# still above the rule's bound (51.8). The shipped network stays frozen; only updater.* trains.
# The rule: docs/training.md, "The local update with a surface-balanced loss" (its continuation, written before this
# run started).
# Run:  doduo train run configs/default_updater_balanced_full.yaml   (add --resume to continue after a stop). Init:
#       runs/default_updater_balanced/model.safetensors (sha256 e03198ea...), made by configs/default_updater_balanced.yaml.
base: default_updater_balanced.yaml
model:
  init: runs/default_updater_balanced/model.safetensors
loss:
  surface_balance: 1.0
seed: 7531
out_dir: runs/default_updater_balanced_full
