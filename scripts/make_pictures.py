"""Regenerate the pictures shown by README.md and docs/ from the shipped default model (``doduo.load()``).

    .venv/bin/python scripts/make_pictures.py                       # all four into docs/images/
    .venv/bin/python scripts/make_pictures.py --only flow track     # some of them
    .venv/bin/python scripts/make_pictures.py --out /tmp/pictures   # elsewhere

Pictures (fixed names):

* ``flow_motorcycle.png`` — Middlebury 2014 Motorcycle (scikit-image's copy): the two images, doduo's
  flow and the ground truth, Middlebury colour wheel (:func:`doduo.viz.flow_to_color`), computed as
  ``doduo eval flow`` does (320x480 working size, errors in original pixels).
* ``track_vtest.gif`` — :func:`doduo.track.track_points` on OpenCV's ``vtest.avi`` (every 2nd frame,
  16 frames, 256-px working size, as ``doduo track``'s default): points on the walking people
  (colours) and a background grid (white), all queried in the first frame; filled discs are
  visible points, rings predicted occluded.
* ``manipulation_plush.gif`` — one episode (seed 0) of the simulated plush task of
  ``doduo eval manipulation`` driven by the model (current view left, goal right).
* ``articulation_axes.png`` — the first three pairs (cabinet, laptop, drawer) of the rendered
  ``doduo eval articulation`` scene (seed 0): the estimated joint (red) and the true one (green).

Everything is seeded and offline; the same model gives the same files. Timings are printed per
picture.
"""
from __future__ import annotations

import argparse
import hashlib
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import torch
from PIL import Image, ImageSequence

ROOT = Path(__file__).resolve().parent.parent
VTEST = Path("/usr/share/doc/opencv-doc/examples/data/vtest.avi")
FILES = {
    "flow": "flow_motorcycle.png",
    "track": "track_vtest.gif",
    "manipulation": "manipulation_plush.gif",
    "articulation": "articulation_axes.png",
}
FONT = cv2.FONT_HERSHEY_SIMPLEX


def _label(img: np.ndarray, text: str, height: int = 22) -> np.ndarray:
    """``img`` with a dark caption bar above it."""
    bar = np.full((height, img.shape[1], 3), 30, np.uint8)
    cv2.putText(bar, text, (6, height - 7), FONT, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
    return np.concatenate([bar, img], 0)


def _save_png(img: np.ndarray, path: Path) -> None:
    Image.fromarray(img).save(path, optimize=True)


# ---------------------------------------------------------------------------------------------------

def make_flow(model, path: Path) -> str:
    from doduo.eval.pairs import epe_scores
    from doduo.eval.stereo import WORKING_SIZE, dense_flow_at, load_motorcycle
    from doduo.viz import flow_to_color, with_flow_key

    left, right, disp = load_motorcycle()
    flow = dense_flow_at(model, left, right, WORKING_SIZE)  # [2, H, W] original pixels
    h, w = disp.shape
    xs = np.arange(w)[None].repeat(h, 0)
    valid = np.isfinite(disp) & (xs - np.nan_to_num(disp, posinf=0) >= -0.5)
    epe = epe_scores(flow[:, valid].T, np.stack([-disp[valid], np.zeros(valid.sum())], -1))["epe"]
    gt = np.stack([np.where(np.isfinite(disp), -disp, np.nan), np.zeros_like(disp)])
    scale = float(np.percentile(np.abs(disp[np.isfinite(disp)]), 99))  # one colour scale for both
    pred_c, gt_c = flow_to_color(flow, max_mag=scale), flow_to_color(gt, max_mag=scale)
    pred_c, gt_c = with_flow_key(pred_c), with_flow_key(gt_c)

    def half(a: np.ndarray) -> np.ndarray:
        return cv2.resize(a, (w // 2, h // 2), interpolation=cv2.INTER_AREA)

    top = np.concatenate([_label(half(left), "source (left view)"), _label(half(right), "target (right view)")], 1)
    bottom = np.concatenate([_label(half(pred_c), f"doduo flow, 320x480 (EPE {epe:.1f} px)"),
                             _label(half(gt_c), "ground truth (black: unknown)")], 1)
    _save_png(np.concatenate([top, bottom], 0), path)
    return f"Motorcycle EPE {epe:.2f} px"


def _read_frames(video: Path, step: int, count: int) -> list[np.ndarray]:
    from doduo.track import iter_frames

    frames = []
    for i, f in enumerate(iter_frames(video, max_frames=step * count)):
        if i % step == 0:
            frames.append(f)
    if len(frames) < count:
        raise RuntimeError(f"{video} has fewer than {step * count} frames")
    return frames[:count]


def _query_points(frames: list[np.ndarray], n_moving: int = 40, grid: tuple = (5, 7)) -> tuple[np.ndarray, np.ndarray]:
    """Points (x, y) of the first frame: ``[M, 2]`` on what moves (away from the median background), ``[G, 2]`` a grid."""
    video = np.stack(frames)
    background = np.median(video, axis=0)
    fg = (np.abs(video[0].astype(np.float32) - background).max(-1) > 30).astype(np.uint8)
    fg = cv2.morphologyEx(fg, cv2.MORPH_OPEN, np.ones((5, 5), np.uint8))
    fg = cv2.erode(fg, np.ones((5, 5), np.uint8))
    h, w = fg.shape
    ys, xs = np.mgrid[6:h:12, 6:w:12]
    cand = np.stack([xs.ravel(), ys.ravel()], 1)
    cand = cand[fg[cand[:, 1], cand[:, 0]] > 0]
    if len(cand) > n_moving:
        cand = cand[np.linspace(0, len(cand) - 1, n_moving).round().astype(int)]
    gy, gx = np.meshgrid((np.arange(grid[0]) + 0.5) * h / grid[0], (np.arange(grid[1]) + 0.5) * w / grid[1], indexing="ij")
    return cand.astype(np.float64), np.stack([gx.ravel(), gy.ravel()], 1)


def make_track(model, path: Path, video: Path = VTEST, step: int = 2, count: int = 16, max_side: int = 256) -> str:
    from doduo.track import OverlayWriter, track_points, video_info
    from doduo.track.overlay import point_colors

    if not video.exists():
        raise FileNotFoundError(f"{video} not found (Debian package opencv-doc)")
    frames = _read_frames(video, step, count)
    moving, background = _query_points(frames)
    pts = np.concatenate([moving, background], 0)
    queries = np.concatenate([np.zeros((len(pts), 1)), pts], 1)  # (t, x, y), all in frame 0
    res = track_points(model, np.stack(frames), queries, max_side=max_side)
    fps = video_info(video)["fps"] / step
    writer = OverlayWriter(path, fps=fps, num_points=len(pts), trail=6, gif_side=384)
    n_moving = len(pts) - len(background)
    writer.colors = np.concatenate([point_colors(max(1, n_moving)), np.full((len(background), 3), 255, np.uint8)])[:len(pts)]
    for t, f in enumerate(frames):
        writer(t, f, res.tracks[t], res.visible[t])
    writer.close()
    vis = res.visible[1:]
    return (f"{n_moving} moving + {len(background)} grid points, {count} frames (0..{step * (count - 1)} step {step}), visible after frame 0: "
            f"{vis[:, :n_moving].mean() * 100:.0f} % / {vis[:, n_moving:].mean() * 100:.0f} %")


def _caption_gif(path: Path, captions: list[str]) -> None:
    """Put a caption bar above every frame of a GIF, one caption per equal-width column; durations kept."""
    with Image.open(path) as gif:
        frames, durations = [], []
        for f in ImageSequence.Iterator(gif):
            durations.append(f.info.get("duration", 100))
            rgb = np.asarray(f.convert("RGB"))
            w = rgb.shape[1] // len(captions)
            bars = [_label(rgb[:, i * w:(i + 1) * w], c)[:22] for i, c in enumerate(captions)]
            frames.append(Image.fromarray(np.concatenate([np.concatenate(bars, 1), rgb[:, :w * len(captions)]], 0)))
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=durations, loop=0)


def make_manipulation(model, path: Path, task_name: str = "plush", seed: int = 0, max_iters: int = 5) -> str:
    from doduo.manipulation import PolicyConfig
    from doduo.manipulation.bench import make_task, run_episode
    from doduo.manipulation.policy import CorrespondencePolicy
    from doduo.manipulation.scene import Camera

    task = make_task(task_name, Camera(size=(256, 256)))
    config = PolicyConfig()
    r = run_episode(task, CorrespondencePolicy(model, config, seed=seed), seed, max_iters, "doduo", path, config)
    _caption_gif(path, ["current view", "goal view"])
    err = ", ".join(f"{k} {r.initial[k] * 100:.2f} -> {v * 100:.2f} cm" for k, v in r.final.items())
    return f"{task_name} seed {seed}: {'success' if r.success else 'failure'} after {r.iterations} actions ({err})"


def make_articulation(model, path: Path, n: int = 3, seed: int = 0) -> str:
    from doduo.articulation.estimate import articulation_from_flow
    from doduo.articulation.joints import Joint
    from doduo.articulation.errors import joint_errors
    from doduo.articulation.rendered_pairs import make_samples
    from doduo.articulation.drawing import draw_joint

    columns, notes = [], []
    for s in make_samples(n, seed=seed, size=(256, 256)):  # cabinet, laptop, drawer: the benchmark's first pairs
        flow = model.flow(s.src_rgb, s.dst_rgb)[0].detach().cpu().numpy()
        try:  # the benchmark's protocol: true moving-part mask, true joint type, stride 2
            res = articulation_from_flow(flow, s.src_depth, s.dst_depth, s.intrinsics, mask=s.mask, joint=s.joint.type,
                                         stride=2, seed=seed)
        except ValueError as exc:  # too few inliers / degenerate motion: show the truth only
            drawn = draw_joint(s.src_rgb, Joint("static", np.zeros(3), np.zeros(3), 0.0), s.intrinsics, gt=s.joint)
            caption, note = f"{s.kind}: fit failed", f"{s.kind} fit failed ({exc})"
        else:
            err = joint_errors(res.joint, s.joint)
            pts = res.pairs.p_src[res.moving][res.joint.inliers] if res.joint.inliers is not None else None
            drawn = draw_joint(s.src_rgb, res.joint, s.intrinsics, points=pts, gt=s.joint)
            unit = "deg" if s.joint.type == "revolute" else "m"
            caption = f"{s.kind}: axis error {err['angle']:.1f} deg"
            note = f"{s.kind} angle {err['angle']:.2f} deg, state error {err['state']:.3f} {unit}"
        columns.append(np.concatenate([_label(drawn, caption), _label(s.dst_rgb, "target frame")], 0))
        notes.append(note)
    sep = np.full((columns[0].shape[0], 4, 3), 255, np.uint8)
    body = np.concatenate(sum(([c, sep] for c in columns), [])[:-1], 1)
    _save_png(_label(body, "red: joint estimated from doduo's correspondences; green: ground truth"), path)
    return "; ".join(notes)


MAKERS = {"flow": make_flow, "track": make_track, "manipulation": make_manipulation, "articulation": make_articulation}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--only", nargs="+", choices=list(FILES), metavar="NAME",
                   help=f"pictures to make (default all): {', '.join(FILES)}")
    p.add_argument("--out", default=str(ROOT / "docs" / "images"), help="output folder (default docs/images)")
    p.add_argument("--model", default=None, help="model name or weights file (default: doduo.load()'s default)")
    p.add_argument("--threads", type=int, default=0, help="torch CPU threads (0 = torch's default)")
    args = p.parse_args(argv)

    import doduo
    from doduo.pretrained import bundled_weights

    if args.threads:
        torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    model = doduo.load(args.model)
    ident = args.model or f"{doduo.DEFAULT_MODEL} ({bundled_weights().name}, sha256 " \
        f"{hashlib.sha256(bundled_weights().read_bytes()).hexdigest()[:16]}…)"
    print(f"model: {ident}; torch threads: {torch.get_num_threads()}", flush=True)
    times = {}
    for name in args.only or list(FILES):
        path = out / FILES[name]
        t0 = time.perf_counter()
        note = MAKERS[name](model, path)
        times[name] = time.perf_counter() - t0
        print(f"{name:>13s}: {path} ({path.stat().st_size / 1024:.0f} KiB) in {times[name]:.1f} s — {note}", flush=True)
    print(f"total {sum(times.values()):.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
