"""`doduo articulation --src RGB DEPTH --dst RGB DEPTH --intrinsics FX FY CX CY -o OUT`,
`doduo articulation bench` and `doduo articulation render` (thin layer over doduo.articulation)."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from .common import device, nonnegative_int, positive_int


def _run_estimate(args: argparse.Namespace) -> int:
    import doduo
    from doduo.articulation import articulation_from_rgbd
    from doduo.articulation.io import read_depth, read_mask
    from doduo.articulation.viz import draw_joint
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
    model = doduo.load(args.model, device=args.device)
    res = articulation_from_rgbd(model, src_rgb, src_depth, dst_rgb, dst_depth, args.intrinsics, mask=mask,
                                 joint=args.joint, stride=args.stride, threshold=args.threshold,
                                 static_camera=not args.moving_camera, seed=args.seed)
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    summary = {**res.to_dict(), "model": args.model or doduo.DEFAULT_MODEL, "intrinsics": list(args.intrinsics),
               "threshold_m": args.threshold}
    (out / "articulation.json").write_text(json.dumps(summary, indent=2))
    from PIL import Image

    pts = res.pairs.p_src[res.moving][res.joint.inliers] if res.joint.inliers is not None else None
    Image.fromarray(draw_joint(src_rgb, res.joint, args.intrinsics, points=pts)).save(out / "articulation.png")
    print(json.dumps(summary, indent=2))
    return 0


def _run_bench(args: argparse.Namespace) -> int:
    import torch

    from doduo.articulation.benchmark import format_tables, run_benchmark
    from doduo.articulation.report import header, make_report, merge_reports

    if args.threads:
        torch.set_num_threads(args.threads)
    old = json.loads(Path(args.merge).read_text()) if args.merge else None
    if old is not None:
        merge_reports(old, make_report({}, {}, vars(args)))  # other settings fail here, before the run
    summaries, rows = run_benchmark(args.methods, n=args.n, seed=args.seed, size=args.size, device=args.device,
                                    progress=args.progress, joint=args.joint, stride=args.stride,
                                    threshold=args.threshold, auto_mask=args.auto_mask)
    for name, s in summaries.items():
        if "skipped" in s:
            print(f"skipped {name}: {s['skipped']}")
    report = make_report(summaries, rows, vars(args), {k: v for k, v in vars(args).items() if k != "func"})
    if old is not None:
        report = merge_reports(old, report)
    table = format_tables(report["summaries"], header=header(report))
    print(table)
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2, default=float))
    if args.markdown:
        Path(args.markdown).write_text(table + "\n")
    return 0


def _run_render(args: argparse.Namespace) -> int:
    from doduo.articulation.io import write_sample
    from doduo.articulation.synthetic import make_samples

    for i, s in enumerate(make_samples(args.n, seed=args.seed, size=(args.size, args.size))):
        info = write_sample(s, Path(args.output) / f"{i:03d}_{s.kind}")
        print(f"{args.output}/{i:03d}_{s.kind}: {info['kind']} {info['joint']['type']} state {info['joint']['state']:.3f}")
    return 0


def _common(p: argparse.ArgumentParser, joint_default: str) -> None:
    from doduo.articulation.rigid import DEFAULT_THRESHOLD

    p.add_argument("--joint", default=joint_default,
                   help=f"joint type: auto, revolute, prismatic, static (bench: known = the true type, or auto); default {joint_default}")
    p.add_argument("--stride", type=positive_int, default=2, help="source pixels are taken every STRIDE pixels")
    p.add_argument("--threshold", type=float, default=DEFAULT_THRESHOLD, help="RANSAC inlier distance in metres")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--device", type=device, default="cpu")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("articulation", help="estimate an object's joint from two RGB-D frames (and its benchmark)",
                       description="Estimate a revolute / prismatic joint from two RGB-D frames. Depth: 16-bit PNG "
                       "in millimetres (see --depth-scale) or .npy float metres; 0 = invalid.")
    p.add_argument("--src", nargs=2, metavar=("RGB", "DEPTH"), help="source colour image and depth map")
    p.add_argument("--dst", nargs=2, metavar=("RGB", "DEPTH"), help="target colour image and depth map")
    p.add_argument("--intrinsics", nargs=4, type=float, metavar=("FX", "FY", "CX", "CY"), help="pinhole intrinsics (pixels)")
    p.add_argument("--mask", help="moving-part mask of the source image (non-zero = part); default: discovered")
    p.add_argument("--model", default=None, help="correspondence model (see `doduo models`); default: doduo")
    p.add_argument("--depth-scale", type=float, default=0.001, help="metres per unit of integer depth files (default mm)")
    p.add_argument("--moving-camera", action="store_true", help="the camera moved: discover the base motion by RANSAC")
    p.add_argument("-o", "--output", help="output folder: articulation.json and articulation.png")
    _common(p, "auto")
    p.set_defaults(func=_run_estimate)
    asub = p.add_subparsers(dest="articulation_command", metavar="{bench,render}")
    b = asub.add_parser("bench", help="rendered benchmark (MuJoCo scenes) with ground truth; prints the paper-style table")
    b.add_argument("--methods", nargs="+", default=["oracle", "doduo", "dinov2-softargmax", "dis"],
                   help="registry names or 'oracle' (true flow); unloadable models are skipped")
    b.add_argument("--n", type=positive_int, default=30, help="number of pairs (cycling cabinet, laptop, drawer)")
    b.add_argument("--size", type=positive_int, default=256, help="image side in pixels")
    b.add_argument("--auto-mask", action="store_true", help="discover the moving part instead of the true mask")
    b.add_argument("--threads", type=nonnegative_int, default=0, help="torch CPU threads (0 = torch default)")
    b.add_argument("--progress", action="store_true")
    b.add_argument("--json", help="write summaries and per-sample rows to this JSON file")
    b.add_argument("--markdown", help="write the tables to this file")
    b.add_argument("--merge", metavar="OLD.json", help="add or replace this run's methods in an earlier --json report "
                   "made with the same settings (e.g. re-measure one model alone); the tables then show all methods")
    _common(b, "known")
    b.set_defaults(func=_run_bench)
    r = asub.add_parser("render", help="write rendered benchmark pairs (PNG + 16-bit depth + mask + gt.json)")
    r.add_argument("output", help="output folder")
    r.add_argument("--n", type=positive_int, default=3)
    r.add_argument("--size", type=positive_int, default=256)
    r.add_argument("--seed", type=int, default=0)
    r.set_defaults(func=_run_render)
