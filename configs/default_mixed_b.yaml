# A second stage-3 candidate for the default model, run beside configs/default_mixed.yaml on the other CPU
# core: it branches from that run's step-1500 snapshot with a new seed (new samples) and a fresh warm-up
# + cosine. The selection rule (docs/training.md, "Model selection") chooses among both runs' snapshots.
# Run:  doduo train run configs/default_mixed_b.yaml   (after runs/default_mixed reached step 1500)
base: default_mixed.yaml
model:
  init: runs/default_mixed/snapshots/step_001500.safetensors
seed: 23456
optim:
  steps: 2000
  lr: 1.5e-4
  warmup_steps: 50
out_dir: runs/default_mixed_b
