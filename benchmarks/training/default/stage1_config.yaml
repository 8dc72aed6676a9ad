data:
  videos:
  - /usr/share/doc/opencv-doc/examples/data/vtest.avi
  - /usr/share/doc/opencv-doc/examples/data/tree.avi
  - /usr/share/doc/opencv-doc/examples/data/Megamind.avi
  frame_dirs:
  - /usr/share/visp-images-data/ViSP-images/mbt/cube
  - /usr/share/visp-images-data/ViSP-images/cube
  - /usr/share/visp-images-data/ViSP-images/mire-2
  interval_seconds:
  - 1.0
  - 3.0
  interval_frames: null
  both_directions: true
  frame_rate: 25.0
  frame_stride: 6
  max_frames_per_clip: 0
  base_size:
  - 240
  - 320
  crop_size:
  - 192
  - 256
  crops_per_frame: 1
  segments: kmeans
  seg_dir: null
  max_segments: 32
  kmeans_clusters: 6
  min_segment_area: 0.05
  cache_dir: runs/cache/default
  batch_size: 2
  num_workers: 1
model:
  backbone: dinov2_vits14
  semantic_prior: true
  candidate_ratio: 0.01
  init: null
loss:
  photometric: 1.0
  featuremetric: 1.0
  distance: 1.0
  smoothness: 0.0
  visible: topk
  top_k: 2
  legacy_warp: true
optim:
  steps: 800
  lr: 0.0002
  betas:
  - 0.9
  - 0.95
  weight_decay: 0.05
  warmup_steps: 50
  cosine_steps: 0
  min_lr: 0.0
  grad_clip: 1.0
out_dir: runs/default
seed: 12345
device: auto
amp: bf16
threads: 1
checkpoint_every: 100
log_every: 5
progress: true
