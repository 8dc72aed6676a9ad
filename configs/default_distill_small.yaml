# Issue 23, item 2: the long distillation run again (configs/default_distill_long.yaml), with small objects moving
# far among the synthetic pairs (synthetic.small_layers: half of them), whose exact labels the student learns
# where the teacher's real-video labels are wrong (benchmarks/training/default_distill_long/teacher_labels.log).
# The rule: docs/training.md, "Distillation with small objects" (written before this run started).
# Run:  doduo train run configs/default_distill_small.yaml   (add --resume to continue after a stop; init and teacher:
#       the shipped file as of 1449732, sha256 1eaa25df...; once replaced, git show 1449732:src/doduo/weights/doduo_dinov2s14.safetensors)
base: default_distill_long.yaml
synthetic:
  small_layers: 0.5
model:
  prior_bf16: false  # the long run's host had no native bf16, so its prior ran in float32; this host has it: kept equal
seed: 24680
optim:
  steps: 1500
snapshot_every: 500
threads: 2
out_dir: runs/default_distill_small
