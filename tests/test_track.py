"""`doduo track` and doduo.track on a small video the test writes (a real texture panning)."""
import csv

import cv2
import numpy as np
import pytest
import skimage.data
from PIL import Image

from fakes import ReadAheadDIS

from doduo.baselines.opencv_flow import DISFlow
from doduo.cli import main
from doduo.track import grid_points, load_points, read_frame, track_video

VEL = (2, 1)  # px per frame
T, H, W = 8, 96, 128


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    img = skimage.data.astronaut()
    path = tmp_path_factory.mktemp("vid") / "pan.avi"
    wr = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (W, H))
    for k in range(T):
        y0, x0 = 150 - VEL[1] * k, 150 - VEL[0] * k  # content moves by +VEL per frame
        wr.write(cv2.cvtColor(np.ascontiguousarray(img[y0:y0 + H, x0:x0 + W]), cv2.COLOR_RGB2BGR))
    wr.release()
    return path


def test_track_video_follows_translation(video):
    pts = np.array([[40.0, 40.0], [80.0, 50.0], [60.0, 30.0]])
    seen = []
    res = track_video(DISFlow(), video, 3, pts, progress=False, on_frame=lambda i, f, p, v: seen.append(i))
    assert seen == list(range(T))  # streamed in order, query frame included
    assert res.tracks.shape == (3, T, 2) and res.query_frame == 3
    truth = pts[:, None] + (np.arange(T) - 3)[None, :, None] * np.array(VEL)  # [3, T, 2]
    inside = np.all((truth > 8) & (truth < [W - 8, H - 8]), -1)
    err = np.linalg.norm(res.tracks - truth, axis=-1)[inside]
    assert np.median(err) < 0.5 and err.max() < 2.0
    assert res.visible[inside].mean() > 0.9
    np.testing.assert_allclose(res.tracks[:, 3], pts)


def test_points_io_and_grid(tmp_path, video):
    (tmp_path / "p.csv").write_text("x,y\n10, 20\n30.5,40\n")
    np.testing.assert_allclose(load_points(tmp_path / "p.csv"), [[10, 20], [30.5, 40]])
    g = grid_points(H, W, 4)
    assert g.shape == (16, 2) and g[:, 0].min() == pytest.approx(W / 8 - 0.5)
    with pytest.raises(ValueError, match="fewer than"):
        read_frame(video, 50)
    (tmp_path / "bad.txt").write_text("hello\n")
    with pytest.raises(ValueError, match="x, y"):
        load_points(tmp_path / "bad.txt")


def test_cli_track_grid_writes_outputs(tmp_path, video):
    out = tmp_path / "res"
    assert main(["track", str(video), "--query-frame", "0", "--grid", "3", "-o", str(out), "--model", "dis",
                 "--overlay", str(tmp_path / "ov.gif"), "--quiet"]) == 0
    d = np.load(out.with_suffix(".npz"))
    assert d["tracks"].shape == (9, T, 2) and d["visible"].shape == (9, T)
    centre = d["tracks"][4]  # the middle grid point starts at the frame centre
    np.testing.assert_allclose(centre[-1] - centre[0], np.array(VEL) * (T - 1), atol=1.0)
    rows = list(csv.DictReader(open(out.with_suffix(".csv"))))
    assert len(rows) == 9 * T and set(rows[0]) == {"point", "frame", "x", "y", "visible", "confidence"}
    gif = Image.open(tmp_path / "ov.gif")
    assert gif.n_frames == T
    assert main(["track", str(video), "--grid", "2", "-o", str(tmp_path / "r2"), "--model", "zero", "--quiet"]) == 0
    cap = cv2.VideoCapture(str(tmp_path / "r2.mp4"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == T


def test_cli_track_errors(tmp_path, capsys):
    assert main(["track", str(tmp_path / "missing.mp4"), "--grid", "2", "-o", str(tmp_path / "x"), "--model", "zero"]) == 1
    assert "not found" in capsys.readouterr().err


def test_read_ahead_match_frames_keeps_frame_order(video):
    pts = np.array([[40.0, 40.0], [80.0, 50.0]])
    seen = []
    a = track_video(ReadAheadDIS(), video, 2, pts, progress=False, on_frame=lambda i, f, p, v: seen.append(i))
    b = track_video(DISFlow(), video, 2, pts, progress=False)
    assert seen == list(range(T))
    np.testing.assert_allclose(a.tracks, b.tracks)


# --------------------------------------------------------------- in-memory videos, per-point queries
def _pan_array() -> np.ndarray:
    img = skimage.data.astronaut()
    return np.stack([img[150 - VEL[1] * k:150 - VEL[1] * k + H, 150 - VEL[0] * k:150 - VEL[0] * k + W] for k in range(T)])


def test_track_points_several_query_frames():
    from doduo.track import track_points

    video = _pan_array()  # [T, H, W, 3] uint8
    xy = np.array([[40.0, 40.0], [80.0, 50.0], [60.0, 30.0], [70.0, 60.0]])
    qt = np.array([0, 3, 3, 7])
    res = track_points(DISFlow(), video, np.c_[qt, xy])
    assert res.tracks.shape == (T, 4, 2) and res.visible.shape == (T, 4) and res.visible.dtype == bool
    truth = xy[None] + (np.arange(T)[:, None] - qt[None])[..., None] * np.array(VEL)  # [T, N, 2], before and after
    np.testing.assert_allclose(res.tracks[qt, np.arange(4)], xy)  # each point at its own query frame
    assert res.visible[qt, np.arange(4)].all() and (res.fb_error[qt, np.arange(4)] == 0).all()
    inside = np.all((truth > 8) & (truth < [W - 8, H - 8]), -1)
    err = np.linalg.norm(res.tracks - truth, axis=-1)[inside]
    assert np.median(err) < 0.5 and err.max() < 2.0
    assert res.visible[inside].mean() > 0.9


def test_track_points_tensor_video_and_errors():
    import torch

    from doduo.track import track_points

    video = _pan_array()
    q = np.array([[2, 50.0, 40.0], [5, 70.0, 45.0]])
    a = track_points(DISFlow(), video, q, fb_threshold=None)
    tensor = torch.from_numpy(video).permute(0, 3, 1, 2).float() / 255.0  # [T, 3, H, W] in [0, 1]
    b = track_points(DISFlow(), tensor[None], torch.from_numpy(q)[None], fb_threshold=None)  # [1, T, ...] too
    np.testing.assert_allclose(a.tracks, b.tracks, atol=1e-4)
    assert np.isnan(a.fb_error[np.arange(T) != 2, 0]).all() and a.visible.all()
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        track_points(DISFlow(), tensor * 255.0, q)
    with pytest.raises(ValueError, match="frame indices"):
        track_points(DISFlow(), video, [[T, 1.0, 1.0]])
    with pytest.raises(ValueError, match=r"\(t, x, y\)"):
        track_points(DISFlow(), video, [[1.0, 1.0]])
    with pytest.raises(ValueError, match=r"\[T, H, W, 3\]"):
        track_points(DISFlow(), video[..., 0], q)


class _SizeRecorder(DISFlow):
    def __init__(self):
        super().__init__()
        self.sizes = set()

    def predict_batch(self, src, dst, with_mask=False):
        self.sizes.add(tuple(src.shape[-2:]))
        return super().predict_batch(src, dst, with_mask=with_mask)


def test_working_resolution_is_bounded_and_tracks_stay_in_video_pixels(video):
    from doduo.track import track_points

    model = _SizeRecorder()
    pts = np.array([[40.0, 40.0], [80.0, 50.0]])
    res = track_video(model, video, 0, pts, progress=False, max_side=64)
    assert model.sizes == {(48, 64)} and model.max_side is None  # restored afterwards
    truth = pts[:, None] + np.arange(T)[None, :, None] * np.array(VEL)
    assert np.median(np.linalg.norm(res.tracks - truth, axis=-1)) < 1.0  # video pixels, not working pixels
    model.sizes.clear()
    track_points(model, _pan_array(), np.c_[[0, 4], pts], max_side=64)
    assert model.sizes == {(48, 64)}
    model.sizes.clear()
    track_points(model, _pan_array(), np.c_[[0, 4], pts])  # no bound: the video's own size
    assert model.sizes == {(H, W)}


def test_cli_track_reports_working_resolution(tmp_path, video, capsys):
    assert main(["track", str(video), "--grid", "2", "-o", str(tmp_path / "r"), "--model", "zero", "--overlay", "none"]) == 0
    assert f"network at {W}x{H}" in capsys.readouterr().out  # smaller than the 256 default: as is
    assert main(["track", str(video), "--grid", "2", "-o", str(tmp_path / "r"), "--model", "zero", "--overlay", "none",
                 "--max-side", "64"]) == 0
    assert "network at 64x48" in capsys.readouterr().out


def test_visibility_rules_flag_an_occluder():
    """A square pasted over part of the scene from frame 4 on: the model's call hides the points under it."""
    import doduo
    from doduo.track import track_points
    from doduo.track.protocol import predict_occlusion

    video = _pan_array().copy()  # [T, H, W, 3]
    rng = np.random.default_rng(0)
    square = (rng.random((40, 40, 3)) * 255).astype(np.uint8)
    video[4:, 30:70, 50:90] = square  # covers these pixels of frames 4..7
    xy = np.array([[70.0, 50.0], [60.0, 45.0], [20.0, 20.0], [110.0, 80.0]])  # two under the square later, two open
    model = doduo.load()
    res = track_points(model, video, np.c_[np.zeros(4), xy], visibility="model")
    hidden, open_ = (slice(5, None), slice(0, 2)), (slice(1, None), slice(2, None))
    assert res.confidence[hidden].max() < 0.5 and res.confidence[open_].min() > 0.5  # the confidence tells them apart
    assert res.visible[hidden].mean() <= 0.5 and res.visible[open_].mean() > 0.9  # the call hides half of them here
    both = track_points(model, video, np.c_[np.zeros(4), xy], visibility="both")
    assert not (both.visible & ~res.visible).any()  # "both" hides at least what the model's call hides
    assert not both.visible[hidden].any() and both.visible[open_].mean() > 0.9
    with pytest.raises(ValueError, match="visibility rule"):
        track_points(model, video, np.c_[np.zeros(4), xy], visibility="magic")
    occ = predict_occlusion(np.zeros((2, 2)), np.zeros(2), np.ones(2), (4, 4), None, visible_call=np.array([True, False]),
                            rule="model")
    assert occ.tolist() == [False, True]
