# The project's default model: CPU training on the real videos that Debian packages ship
# (opencv-doc samples; ViSP real image sequences, never the mbt-depth/Castle-simu benchmark).
# Run:  doduo train cache configs/default.yaml   (precompute DINOv2 tokens + segments, once)
#       doduo train run configs/default.yaml         (add --resume to continue)
data:
  videos:
    - /usr/share/doc/opencv-doc/examples/data/vtest.avi
    - /usr/share/doc/opencv-doc/examples/data/tree.avi
    - /usr/share/doc/opencv-doc/examples/data/Megamind.avi
  frame_dirs:
    - /usr/share/visp-images-data/ViSP-images/mbt/cube
    - /usr/share/visp-images-data/ViSP-images/cube
    - /usr/share/visp-images-data/ViSP-images/mire-2
  interval_seconds: [1.0, 3.0]
  frame_rate: 25.0
  frame_stride: 6
  base_size: [240, 320]
  crop_size: [192, 256]
  crops_per_frame: 1
  segments: kmeans
  max_segments: 32
  min_segment_area: 0.05  # built-in segments are often tiny fragments: keep large regions
  cache_dir: runs/cache/default
  batch_size: 2
  num_workers: 1
model:
  backbone: dinov2_vits14
  semantic_prior: true
  candidate_ratio: 0.01
loss:
  photometric: 1.0
  featuremetric: 1.0
  distance: 1.0
  smoothness: 0.0
  visible: topk
  top_k: 2
optim:
  steps: 800
  lr: 2.0e-4
  betas: [0.9, 0.95]
  weight_decay: 0.05
  warmup_steps: 50
  grad_clip: 1.0
out_dir: runs/default
seed: 12345
amp: bf16
threads: 1  # under CPU contention one OpenMP thread is ~10x faster per step than two (measured)
checkpoint_every: 100
log_every: 5
