# Issue 23: the learned local update (configs/default_updater.yaml) continued on synthetic pairs of which half have
# small layers moving far (synthetic.small_layers: 0.5), since its 3000-step run moved such objects towards the
# background as shipped (small-object EPE 51.3 -> 56.7 px). The shipped network stays frozen; only updater.* trains.
# The rule: docs/training.md, "The local update with small objects" (written before this run started).
# Run:  doduo train run configs/default_updater_small.yaml   (add --resume to continue after a stop). Init: the
#       final weights of configs/default_updater.yaml (runs/default_updater/model.safetensors, sha256 66dea18c...),
#       made by `doduo train run configs/default_updater.yaml` from the shipped file 1eaa25df...
base: default_updater.yaml
model:
  init: runs/default_updater/model.safetensors
synthetic:
  small_layers: 0.5
seed: 13579
optim:
  steps: 1500
  lr: 2.0e-4
  warmup_steps: 50
out_dir: runs/default_updater_small
