"""Frame-pair data: video / frame-folder sources, pair sampling, crops, segments, sampler positions."""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from PIL import Image

from doduo.train.config import DataConfig
from doduo.train.data import PairDataset, PositionSampler, offsets_for, one_hot_segments, quadrant_ids
from doduo.train.segment import FeatureSegmenter, kmeans_cosine, write_ids_png
from doduo.train.media import FrameFolderClip, VideoClip, discover_clips


def _frame(i: int, h: int = 48, w: int = 64) -> np.ndarray:
    """A textured frame whose content shifts by i pixels (and encodes i in its brightness)."""
    rng = np.random.default_rng(0)
    tex = (rng.random((h, w + 64, 3)) * 200).astype(np.uint8)
    img = tex[:, i:i + w].copy()
    img[:4, :4] = min(255, 10 * i)
    return img


@pytest.fixture()
def video(tmp_path) -> Path:
    path = tmp_path / "clip.avi"
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (64, 48))
    for i in range(20):
        vw.write(cv2.cvtColor(_frame(i), cv2.COLOR_RGB2BGR))
    vw.release()
    return path


@pytest.fixture()
def vos(tmp_path) -> Path:
    """A YouTube-VOS style tree: JPEGImages/<video>/<frame>.jpg + seg_mask2former/<video>/<frame>.png."""
    root = tmp_path / "vos"
    for v in ("a", "b"):
        (root / "JPEGImages" / v).mkdir(parents=True)
        for i in range(12):
            Image.fromarray(_frame(i)).save(root / "JPEGImages" / v / f"{i * 5:05d}.jpg")
            ids = np.zeros((48, 64), np.int64)
            ids[:, 32:] = 1
            ids[:8] = 40  # >= 32: dropped
            write_ids_png(ids, root / "seg_mask2former" / v / f"{i * 5:05d}.png")
    return root


def test_video_clip_reads_exact_frames(video):
    clip = VideoClip(video)
    assert clip.num_frames == 20 and clip.fps == pytest.approx(10.0)
    for i in (7, 3, 15, 16, 0):  # backward seeks, short forward skips
        got = clip.read(i)
        assert np.abs(got[:4, :4].astype(int) - min(255, 10 * i)).mean() < 12
    with pytest.raises(IndexError):
        clip.read(20)


def test_discover_youtube_vos_layout(vos):
    clips = discover_clips(frame_dirs=[str(vos)], frame_rate=24)
    assert [c.name for c in clips] == ["a", "b"] and all(isinstance(c, FrameFolderClip) for c in clips)
    assert clips[0].num_frames == 12 and clips[0].frame_name(3) == "00015"
    with pytest.raises(ValueError, match="no training clips"):
        discover_clips()


def test_offsets_seconds_frames_and_directions(video):
    clip = VideoClip(video)  # 10 fps
    secs = offsets_for(clip, DataConfig(interval_seconds=[1.0, 1.5]))
    assert sorted(secs.tolist()) == [-15, -14, -13, -12, -11, -10, 10, 11, 12, 13, 14, 15]
    frames = offsets_for(clip, DataConfig(interval_frames=[5, 15], both_directions=False))
    assert frames.tolist() == list(range(5, 16))
    strided = offsets_for(clip, DataConfig(interval_frames=[5, 15], frame_stride=4, both_directions=False))
    assert strided.tolist() == [8, 12]


def test_pairs_deterministic_in_range_and_cropped(video):
    cfg = DataConfig(interval_frames=[2, 5], base_size=[48, 64], crop_size=[32, 48], segments="quadrants")
    ds = PairDataset([VideoClip(video)], cfg, seed=3)
    specs = [ds.spec(n) for n in range(200)]
    assert specs == [PairDataset([VideoClip(video)], cfg, seed=3).spec(n) for n in range(200)]
    assert specs != [PairDataset([VideoClip(video)], cfg, seed=4).spec(n) for n in range(200)]
    d = np.array([s.dst - s.src for s in specs])
    assert np.all((np.abs(d) >= 2) & (np.abs(d) <= 5)) and (d < 0).any() and (d > 0).any()
    assert all(0 <= s.dst < 20 for s in specs)
    tops = {s.crop_src.top for s in specs}
    assert len(tops) > 5 and max(tops) <= 16  # independent random crops, inside the frame
    item = ds[0]
    assert item["src"].shape == (3, 32, 48) and item["dst"].shape == (3, 32, 48)
    assert 0.0 <= item["src"].min() and item["src"].max() <= 1.0
    assert item["has_seg"] and set(item["seg"].unique().tolist()) == {0, 1, 2, 3}


def test_fixed_crops_repeat(video):
    cfg = DataConfig(interval_frames=[2, 5], base_size=[48, 64], crop_size=[32, 48], crops_per_frame=2)
    ds = PairDataset([VideoClip(video)], cfg, seed=0)
    crops: dict[int, set] = {}
    for n in range(300):
        s = ds.spec(n)
        crops.setdefault(s.src, set()).add(s.crop_src)
    assert max(len(v) for v in crops.values()) <= 2


def test_png_segments_ids_over_32_dropped(vos):
    cfg = DataConfig(frame_dirs=[str(vos)], interval_frames=[1, 3], base_size=[48, 64], crop_size=[48, 64],
                     seg_dir=str(vos / "seg_mask2former"))
    ds = PairDataset(discover_clips(frame_dirs=[str(vos)]), cfg, seed=0)
    item = ds[0]
    assert item["has_seg"]
    segs = one_hot_segments(item["seg"][None], 32)  # [1, 32, H, W]
    assert segs.shape == (1, 32, 48, 64)
    assert segs[0, :, :8].sum() == 0  # id 40 dropped
    assert segs[0, 1, 8:, 32:].all() and segs[0, 0, 8:, :32].all()
    bad = DataConfig(**{**cfg.__dict__, "seg_dir": str(vos / "nowhere")})
    with pytest.raises(FileNotFoundError, match="train cache"):
        PairDataset(discover_clips(frame_dirs=[str(vos)]), bad, seed=0)[0]


def test_crop_larger_than_base_is_an_error(video):
    with pytest.raises(ValueError, match="crop_size"):
        PairDataset([VideoClip(video)], DataConfig(base_size=[32, 32], crop_size=[48, 48]), seed=0)


def test_position_sampler_resumes_and_splits_ranks():
    full = list(PositionSampler(0, 6, batch_size=2))
    assert full == list(range(12))
    assert list(PositionSampler(3, 6, batch_size=2)) == full[6:]
    r0 = list(PositionSampler(0, 3, batch_size=2, rank=0, world=2))
    r1 = list(PositionSampler(0, 3, batch_size=2, rank=1, world=2))
    assert sorted(r0 + r1) == list(range(12)) and not set(r0) & set(r1)


def test_quadrants_and_one_hot():
    q = quadrant_ids(4, 6)
    assert q[0, 0] == 0 and q[0, 5] == 1 and q[3, 0] == 2 and q[3, 5] == 3
    oh = one_hot_segments(torch.tensor([[[-1, 0], [1, 31]]]), 32)
    assert oh[0, :, 0, 0].sum() == 0 and oh[0, 31, 1, 1] == 1 and oh.sum() == 3


def test_feature_segmenter_separates_two_objects():
    h, w = 4, 6
    tokens = torch.zeros(h, w, 8)
    tokens[:, :3, 0] = 1.0  # left object
    tokens[:, 3:, 1] = 1.0  # right object
    tokens += 0.01 * torch.randn(h, w, 8, generator=torch.Generator().manual_seed(0))
    labels = kmeans_cosine(tokens.view(-1, 8), 2).view(h, w)
    assert (labels[:, :3] == labels[0, 0]).all() and (labels[:, 3:] != labels[0, 0]).all()
    image = np.zeros((32, 48, 3), np.uint8)
    image[:, 24:] = 200
    ids = FeatureSegmenter(clusters=2, superpixel_size=16)(image, tokens.view(-1, 8), (h, w))
    assert ids.shape == (32, 48)
    assert len(np.unique(ids[:, :22])) == 1 and len(np.unique(ids[:, 26:])) == 1 and ids[0, 0] != ids[0, 47]

