# The project's default model (stage 3): continue from stage 2 (configs/default_stage2.yaml) on every
# offline source of unlabeled imagery, mixing the paper's self-supervised losses on real video pairs
# with supervised synthetic motion (exact flow rendered from unlabeled photos and video frames).
# Never evaluation data: no opencv-doc / scikit-image still, nothing of Middlebury, mbt-depth or the stress set.
# Run:  doduo train run configs/default_mixed.yaml        (add --resume to continue after a stop)
base: default.yaml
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
  frame_stride: 1        # every decodable frame
  crops_per_frame: 0     # a fresh random crop every time
  cache_dir: null        # fresh crops are not cacheable
  num_workers: 1
synthetic:
  ratio: 0.8
  photo_dirs:            # Debian wallpaper packages (installed by scripts/setup.sh)
    - /usr/share/backgrounds
    - /usr/share/wallpapers
  holdout_every: 10      # every 10th photo is the model-selection set, never trained on
model:
  init: runs/default_stage2/model.safetensors
  prior_bf16: true
  candidate_ratio: 0.1   # 10 % of the target cells (the paper: 1 %), see docs/training.md "Candidate ratio"
loss:
  visible: topk+motion   # moving pixels of the pair become one more visible region (doduo.train.motion)
  legacy_warp: false
  flow: 1.0
optim:
  steps: 2400
  lr: 2.0e-4
  warmup_steps: 100
out_dir: runs/default_mixed
threads: 1
checkpoint_every: 100
log_every: 10
snapshot_every: 500
