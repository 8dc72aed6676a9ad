"""`doduo articulation --src RGB DEPTH --dst RGB DEPTH --intrinsics FX FY CX CY -o OUT` and
`doduo articulation render` (thin layer over doduo.articulation; the benchmark is `doduo eval articulation`)."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from .common import add_model_options, load_model_from_args, model_name, positive_int


def _run_estimate(args: argparse.Namespace) -> int:
    from doduo.articulation import articulation_from_rgbd
    from doduo.articulation.depth_files import read_depth, read_mask
    from doduo.articulation.drawing import draw_joint
    from doduo.io import read_image

    missing = [f for f in ("src", "dst", "intrinsics", "output") if getattr(args, f) is None]
    if missing:
        raise ValueError(f"missing --{', --'.join(m if m != 'output' else 'output/-o' for m in missing)}; "
                         "see `doduo articulation --help`")
    # as stored, like the depth maps and the mask: an EXIF rotation of the RGB alone would misalign them
    src_rgb, dst_rgb = read_image(args.src[0], upright=False), read_image(args.dst[0], upright=False)
    src_depth, dst_depth = read_depth(args.src[1], args.depth_scale), read_depth(args.dst[1], args.depth_scale)
    for name, rgb, depth in (("src", src_rgb, src_depth), ("dst", dst_rgb, dst_depth)):
        if rgb.shape[:2] != depth.shape:
            raise ValueError(f"--{name}: image {rgb.shape[:2]} and depth {depth.shape} sizes differ; register depth to colour")
    mask = read_mask(args.mask) if args.mask else None
    joint_threshold(args)
    model = load_model_from_args(args)
    res = articulation_from_rgbd(model, src_rgb, src_depth, dst_rgb, dst_depth, args.intrinsics, mask=mask,
                                 joint=args.joint, stride=args.stride, threshold=args.threshold,
                                 static_camera=not args.moving_camera, seed=args.seed)
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    summary = {**res.to_dict(), "model": model_name(args), "intrinsics": list(args.intrinsics),
               "threshold_m": args.threshold}
    (out / "articulation.json").write_text(json.dumps(summary, indent=2))
    from PIL import Image

    pts = res.pairs.p_src[res.moving][res.joint.inliers] if res.joint.inliers is not None else None
    Image.fromarray(draw_joint(src_rgb, res.joint, args.intrinsics, points=pts)).save(out / "articulation.png")
    print(json.dumps(summary, indent=2))
    return 0


def _run_render(args: argparse.Namespace) -> int:
    from doduo.articulation.depth_files import write_sample
    from doduo.articulation.rendered_pairs import make_samples

    for i, s in enumerate(make_samples(args.n, seed=args.seed, size=(args.size, args.size))):
        info = write_sample(s, Path(args.output) / f"{i:03d}_{s.kind}")
        print(f"{args.output}/{i:03d}_{s.kind}: {info['kind']} {info['joint']['type']} state {info['joint']['state']:.3f}")
    return 0


def add_joint_options(p: argparse.ArgumentParser, joint_default: str) -> None:
    """--joint, --stride, --threshold, --seed: the joint fit of the estimate and of its benchmark (the commands
    call :func:`joint_threshold` before using them: the parser does not import the fitting code)."""
    p.add_argument("--joint", default=joint_default,
                   help=f"joint type: auto, revolute, prismatic, static (benchmark: known = the true type, or auto); default {joint_default}")
    p.add_argument("--stride", type=positive_int, default=2, help="source pixels are taken every STRIDE pixels")
    p.add_argument("--threshold", type=float, default=None,
                   help="RANSAC inlier distance in metres; default: doduo.articulation.DEFAULT_THRESHOLD (0.03)")
    p.add_argument("--seed", type=int, default=0)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("articulation", help="estimate an object's joint from two RGB-D frames",
                       description="Estimate a revolute / prismatic joint from two RGB-D frames. Depth: 16-bit PNG "
                       "in millimetres (see --depth-scale) or .npy float metres; 0 = invalid.")
    p.add_argument("--src", nargs=2, metavar=("RGB", "DEPTH"), help="source colour image and depth map")
    p.add_argument("--dst", nargs=2, metavar=("RGB", "DEPTH"), help="target colour image and depth map")
    p.add_argument("--intrinsics", nargs=4, type=float, metavar=("FX", "FY", "CX", "CY"), help="pinhole intrinsics (pixels)")
    p.add_argument("--mask", help="moving-part mask of the source image (non-zero = part); default: discovered")
    p.add_argument("--depth-scale", type=float, default=0.001, help="metres per unit of integer depth files (default mm)")
    p.add_argument("--moving-camera", action="store_true", help="the camera moved: discover the base motion by RANSAC")
    p.add_argument("-o", "--output", help="output folder: articulation.json and articulation.png")
    add_joint_options(p, "auto")
    add_model_options(p)
    p.set_defaults(func=_run_estimate)
    asub = p.add_subparsers(dest="articulation_command", metavar="{render}")
    r = asub.add_parser("render", help="write rendered benchmark pairs (PNG + 16-bit depth + mask + gt.json)")
    r.add_argument("output", help="output folder")
    r.add_argument("--n", type=positive_int, default=3)
    r.add_argument("--size", type=positive_int, default=256)
    r.add_argument("--seed", type=int, default=0)
    r.set_defaults(func=_run_render)


def joint_threshold(args: argparse.Namespace) -> argparse.Namespace:
    """``args`` with ``--threshold`` set to the library's default when it was not given (in place)."""
    if args.threshold is None:
        from doduo.articulation.rigid import DEFAULT_THRESHOLD

        args.threshold = DEFAULT_THRESHOLD
    return args
