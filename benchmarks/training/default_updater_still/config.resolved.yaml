data:
  videos:
  - /usr/share/doc/opencv-doc/examples/data/vtest.avi
  - /usr/share/doc/opencv-doc/examples/data/tree.avi
  - /usr/share/doc/opencv-doc/examples/data/Megamind.avi
  - /usr/share/doc/opencv-doc/examples/data/Megamind_bugy.avi
  - /usr/share/visp-images-data/ViSP-images/video/cube.mpeg
  frame_dirs:
  - /usr/share/visp-images-data/ViSP-images/mbt/cube
  - /usr/share/visp-images-data/ViSP-images/cube
  - /usr/share/visp-images-data/ViSP-images/mire-2
  - /usr/share/visp-images-data/ViSP-images/ellipse-1
  - /usr/share/visp-images-data/ViSP-images/line
  interval_seconds:
  - 1.0
  - 3.0
  interval_frames: null
  both_directions: true
  frame_rate: 25.0
  frame_stride: 1
  max_frames_per_clip: 0
  base_size:
  - 240
  - 320
  crop_size:
  - 192
  - 256
  crops_per_frame: 0
  segments: kmeans
  seg_dir: null
  max_segments: 32
  kmeans_clusters: 6
  min_segment_area: 0.05
  cache_dir: null
  batch_size: 2
  num_workers: 1
model:
  backbone: dinov2_vits14
  semantic_prior: true
  candidate_ratio: 0.1
  init: runs/default_updater_balanced_full/model.safetensors
  upsampler: convex
  updater: local
  train_only:
  - updater.
  prior_bf16: true
synthetic:
  ratio: 1.0
  photo_dirs:
  - /usr/share/backgrounds
  - /usr/share/wallpapers
  exclude: []
  video_backgrounds: 0.3
  holdout_every: 10
  max_shift: 0.2
  max_rotation: 12.0
  scale:
  - 0.8
  - 1.25
  perspective: 0.06
  max_layers: 3
  layer_rotation: 25.0
  nonrigid: 0.03
  small_motion: 0.5
  ordinary_motion: 0.0
  small_layers: 0.5
  photometric: true
loss:
  photometric: 1.0
  featuremetric: 1.0
  distance: 1.0
  smoothness: 0.0
  visible: topk+motion
  top_k: 2
  legacy_warp: false
  flow: 1.0
  distill: 0.0
  teacher: null
  distill_round_trip: 2.0
  surface_balance: 1.0
optim:
  steps: 1000
  lr: 0.00015
  betas:
  - 0.9
  - 0.95
  weight_decay: 0.05
  warmup_steps: 50
  cosine_steps: 0
  min_lr: 0.0
  grad_clip: 1.0
out_dir: runs/default_updater_still
seed: 1357
device: auto
amp: bf16
threads: 2
checkpoint_every: 100
snapshot_every: 500
log_every: 10
progress: true
