"""``doduo track VIDEO``: track points from a query frame through a video (thin wrapper over doduo.track)."""
from __future__ import annotations

import argparse
from pathlib import Path

from ..track.protocol import FB_THRESHOLD, VISIBILITY_RULES
from .common import add_model_options, check_outputs, load_model_from_args, nonnegative_int, positive_float, positive_int


def register(subparsers) -> None:
    """Add the ``track`` command."""
    p = subparsers.add_parser("track", help="track points through a video by direct query-frame matching")
    p.add_argument("video", help="video file (anything OpenCV decodes: mp4, avi, ...)")
    p.add_argument("--query-frame", type=nonnegative_int, default=0, help="index of the frame the points are given in (default 0)")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--points", help="points file: .npy [N, 2] or text/CSV with 'x, y' rows (pixels of the query frame)")
    src.add_argument("--grid", type=positive_int, help="track an N x N grid of points")
    p.add_argument("-o", "--output", required=True, help="output prefix: writes OUT.npz and OUT.csv (OUT's dots are kept)")
    p.add_argument("--overlay", default=None, help="overlay video (.mp4/.avi/.gif); default OUT.mp4, 'none' to skip")
    p.add_argument("--fb-threshold", type=positive_float, default=FB_THRESHOLD,
                   help=f"forward-backward visibility threshold, px at a 256-px longer side (default {FB_THRESHOLD:g})")
    p.add_argument("--visibility", choices=VISIBILITY_RULES, default="model",
                   help="occlusion rule: the model's calibrated visibility call (default), the forward-backward "
                        "check against --fb-threshold (fb, the paper's), or both")
    p.add_argument("--no-backward", action="store_true", help="skip the separate backward matches of the fb rule (faster)")
    p.add_argument("--max-side", type=nonnegative_int, default=None,
                   help="longer side of the working resolution (default 256, as TAP-Vid's protocol; 0 = the video's own "
                        "size, slow: cost grows faster than the pixel count); tracks are reported in video pixels")
    p.add_argument("--max-frames", type=positive_int, default=None, help="stop after this many frames")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_model_options(p)
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from ..track import (DEFAULT_MAX_SIDE, OverlayWriter, grid_points, load_points, output_paths, save_tracks, track_video,
                         video_info, working_side)

    npz, csv_path, mp4 = output_paths(args.output, ".npz", ".csv", ".mp4")
    overlay_path = None if (args.overlay or "").lower() == "none" else Path(args.overlay or mp4)
    check_outputs([npz, csv_path] + ([overlay_path] if overlay_path else []), [args.video, args.points])
    if args.max_frames is not None and args.query_frame >= args.max_frames:
        raise ValueError(f"--query-frame {args.query_frame} is beyond --max-frames {args.max_frames}")
    info = video_info(args.video)
    points = load_points(args.points) if args.points else grid_points(info["height"], info["width"], args.grid)
    model = load_model_from_args(args)
    max_side = DEFAULT_MAX_SIDE if args.max_side is None else args.max_side
    if not args.quiet:
        with working_side(model, max_side):
            sizes = model.describe_sizes(info["height"], info["width"])
        print(f"tracking {len(points)} points of frame {args.query_frame} through {info['frames']} frames "
              f"({info['width']}x{info['height']}): {sizes}", flush=True)
    writer = OverlayWriter(overlay_path, info["fps"], len(points)) if overlay_path else None
    try:
        res = track_video(model, args.video, args.query_frame, points, fb_threshold=None if args.no_backward else args.fb_threshold,
                          max_frames=args.max_frames, progress=not args.quiet, on_frame=writer, max_side=max_side,
                          visibility=args.visibility)
    finally:
        if writer is not None:
            writer.close()
    npz, csv_path = save_tracks(res, args.output)
    n, t = res.visible.shape
    print(f"tracked {n} points through {t} frames ({100 * res.visible.mean():.1f}% visible): {npz}, {csv_path}"
          + (f", {overlay_path}" if overlay_path else ""))
    return 0
