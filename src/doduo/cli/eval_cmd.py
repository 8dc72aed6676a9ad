"""The ``doduo eval`` group: ``tapvid``, ``flow`` and ``castle-pickle`` (thin wrappers over :mod:`doduo.eval`);
``articulation`` and ``manipulation`` come from their own modules.

Every benchmark is spelled the same way (:func:`add_report_options`): ``--methods`` (the methods
compared; ``doduo`` stands for ``--model`` and the model options), ``--json`` (the report, with its
``record`` block: :mod:`doduo.eval.record`), ``--markdown`` (its table), ``--merge OLD.json`` (add or
replace this run's methods in an earlier report of the same settings), ``--quiet`` (no progress) and
``--threads`` (torch CPU threads)."""
from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Optional

from ..track.protocol import FB_THRESHOLD, VISIBILITY_RULES
from .common import (DODUO_METHOD_HELP, add_model_options, add_report_options, apply_threads, load_model_from_args, read_merge,
                     method_options, model_name, positive_float, positive_int)

SUMMARY_KEYS = ("aj_oracle", "aj_honest", "delta_avg", "oa_honest", "ad")
FLOW_METHODS = ("zero", "dis", "farneback")  # `eval flow` default: the offline baselines


def register(subparsers) -> None:
    """Add the ``eval`` command group: every benchmark."""
    from . import eval_articulation_cmd, eval_manipulation_cmd

    p = subparsers.add_parser("eval", help="benchmarks: TAP-Vid protocol, flow with ground truth, articulation, manipulation")
    sub = p.add_subparsers(dest="eval_command", metavar="BENCHMARK")

    t = sub.add_parser("tapvid", help="TAP-Vid protocol on a TAP-Vid pickle (resumable; torchrun shards it)")
    t.add_argument("--data", required=True, help="TAP-Vid pickle (tapvid_davis.pkl layout or a list of videos)")
    t.add_argument("--query-mode", choices=("first", "strided"), default="first")
    t.add_argument("--raster", type=positive_int, default=256,
                   help="side of the square evaluation raster the videos are resized to (TAP-Vid: 256)")
    t.add_argument("--fb-threshold", type=positive_float, default=FB_THRESHOLD,
                   help=f"forward-backward occlusion threshold in raster px (honest AJ); default {FB_THRESHOLD:g}")
    t.add_argument("--conf-threshold", type=float, default=None, help="also occlude when confidence is below this")
    t.add_argument("--visibility", choices=VISIBILITY_RULES, default="fb",
                   help="occlusion rule of aj_honest: the forward-backward check (fb, the paper's; default), the model's "
                        "calibrated visibility call, or both (aj_honest_model is always reported)")
    t.add_argument("--no-backward", action="store_true", help="skip backward matches (honest AJ then uses confidence only)")
    t.add_argument("--max-videos", type=positive_int, default=None, help="evaluate only the first N videos")
    add_report_options(t, json_required=True, table=False, merge=False,
                       json_help="output JSON (per-video + mean); OUT.partial.json holds progress "
                                 "(OUT.partial.rankR.json under torchrun, which shards the videos over its processes)")
    t.add_argument("--predictions", default=None,
                   help="predicted tracks + visibility, TAP-Vid layout (.npz); default OUT.tracks.npz beside --json, 'none' to skip")
    add_model_options(t)
    t.set_defaults(func=_tapvid)

    b = sub.add_parser("flow", help="flow and matching with real ground truth (Castle, Motorcycle, stress set), side by side")
    b.add_argument("--methods", nargs="+", default=list(FLOW_METHODS),
                   help=f"models to compare: registry names or weights files; default {' '.join(FLOW_METHODS)}")
    add_report_options(b, json_required=True)
    b.add_argument("--quick", action="store_true", help="tiny versions of every benchmark (tests, smoke checks)")
    b.add_argument("--only", nargs="+", default=None, help="run only these benchmarks (motorcycle, castle, stress)")
    b.add_argument("--append", action="store_true",
                   help="short for --merge with the --json file: add these models to the results already in it (same settings)")
    add_model_options(b, model_help=DODUO_METHOD_HELP + " (its row is named by them, e.g. 'doduo (bf16)')")
    b.set_defaults(func=_flow)

    c = sub.add_parser("castle-pickle", help="write the ViSP Castle-simu benchmark video as a TAP-Vid pickle (DAVIS layout)")
    c.add_argument("output", help="output .pkl")
    c.add_argument("--points", type=positive_int, default=256, help="query points (default 256)")
    c.add_argument("--stride", type=positive_int, default=1, help="use every k-th frame (default 1: all 40)")
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--root", default=None, help="Castle-simu folder (default: Debian visp-images-data location)")
    c.set_defaults(func=_castle_pickle)

    eval_articulation_cmd.register(sub)
    eval_manipulation_cmd.register(sub)
    p.set_defaults(func=lambda args: p.print_help() or 2)


def _tapvid(args: argparse.Namespace) -> int:
    from ..distributed import device_for, world_from_env
    from ..eval.runner import evaluate_tapvid
    from ..eval.tapvid_protocol import ProtocolConfig

    if args.raster < 16:
        raise ValueError(f"--raster must be >= 16, got {args.raster}")
    if not Path(args.data).is_file():
        raise FileNotFoundError(f"TAP-Vid file not found: {args.data}")
    apply_threads(args)
    world = world_from_env()
    model = load_model_from_args(args, device=device_for(args.device, world))
    config = ProtocolConfig(query_mode=args.query_mode, fb_threshold=None if args.no_backward else args.fb_threshold,
                            conf_threshold=args.conf_threshold, visibility=args.visibility, backward=not args.no_backward)
    predictions = _predictions_path(args.json, args.predictions)
    res = evaluate_tapvid(model, args.data, config, (args.raster, args.raster), out=args.json, progress=not args.quiet,
                          model_name=model_name(args), max_videos=args.max_videos, predictions_path=predictions, world=world)
    if res is None:  # not rank 0: rank 0 reports
        return 0
    print(json.dumps({k: round(res["mean"][k], 4) for k in SUMMARY_KEYS if k in res["mean"]}))
    print(f"wrote {args.json}" + (f" and {predictions}" if predictions is not None else "")
          + (f" ({len(res['per_video'])} videos from {world.size} processes)" if world.distributed else ""))
    return 0


def _predictions_path(out: str, value) -> Optional[Path]:
    if value is not None and value.lower() == "none":
        return None
    if value is not None:
        return Path(value)
    out = Path(out)
    return out.with_name(out.stem + ".tracks.npz")


def _castle_pickle(args: argparse.Namespace) -> int:
    from ..eval.castle import castle_tapvid
    from ..eval.tapvid import write_tapvid_pickle

    if args.stride < 1:
        raise ValueError(f"--stride must be >= 1, got {args.stride}")
    entry = castle_tapvid(args.root, num_points=args.points, frames=range(1, 41, args.stride), seed=args.seed)
    write_tapvid_pickle(args.output, {"castle-simu": entry})
    print(f"wrote {args.output}: {entry['video'].shape[0]} frames, {entry['points'].shape[0]} tracks")
    return 0


def _flow(args: argparse.Namespace) -> int:
    from ..eval.benchmarks import merge_results, run_benchmarks, write_markdown
    from ..eval.resume import write_json_atomic

    apply_threads(args)
    methods, options = method_options(args, args.methods)
    merge = args.merge or (args.json if args.append and Path(args.json).is_file() else None)
    old = read_merge(merge)
    res = run_benchmarks(methods, quick=args.quick, only=args.only, device=args.device, progress=not args.quiet,
                         options=options)
    if old is not None:
        res = merge_results(old, res)
    write_json_atomic(args.json, res)
    if args.markdown:
        Path(args.markdown).write_text(write_markdown(res))
    print(f"wrote {args.json}" + (f" and {args.markdown}" if args.markdown else ""))
    return 0
