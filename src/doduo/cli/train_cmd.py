"""The ``doduo train`` group: ``run`` (train / resume a config), ``cache``, ``plot``, ``release``, ``validate``."""
from __future__ import annotations

import argparse

from .common import nonnegative_int, positive_int


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``train`` command group."""
    g = subparsers.add_parser("train", help="self-supervised training on raw video: run, cache, plot, release, validate "
                              "(see docs/training.md)")
    sub = g.add_subparsers(dest="train_command", metavar="SUBCOMMAND")

    p = sub.add_parser("run", help="train (or resume) a YAML config")
    p.add_argument("config", help="YAML config (e.g. configs/default.yaml)")
    p.add_argument("overrides", nargs="*", help="key=value overrides, e.g. optim.steps=100 data.batch_size=2")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--resume", action="store_true",
                      help="continue the run in out_dir from its last checkpoint (its config must be unchanged)")
    mode.add_argument("--overwrite", action="store_true",
                      help="start afresh in an out_dir that holds a run, deleting that run's files")
    p.add_argument("--allow-config-change", action="store_true",
                   help="with --resume: go on with a changed config (recorded as config.resume_stepN.yaml beside "
                        "the original config.yaml)")
    p.set_defaults(func=_train)

    c = sub.add_parser("cache", help="precompute frozen features + segments of a training config")
    c.add_argument("config")
    c.add_argument("overrides", nargs="*")
    c.add_argument("--batch", type=positive_int, default=4, help="frames per backbone batch")
    c.set_defaults(func=_cache)

    pl = sub.add_parser("plot", help="plot loss curves of runs (metrics.csv) to a PNG")
    pl.add_argument("csv", nargs="+", help="metrics.csv files or run folders")
    pl.add_argument("-o", "--out", default="loss_curves.png")
    pl.add_argument("--smooth", type=positive_int, default=1, help="moving-average window (log rows)")
    pl.set_defaults(func=_plot)

    e = sub.add_parser("release", help="write a run's last checkpoint (or a snapshot) as inference weights "
                       "(.safetensors + .json)")
    e.add_argument("run", help="run folder (holds config.yaml and last.pt)")
    e.add_argument("-o", "--out", required=True, help="output .safetensors path")
    e.add_argument("--snapshot", help="release this snapshot of the run (snapshots/step_XXXXXX.safetensors) instead of last.pt")
    e.add_argument("--steps-before", type=nonnegative_int, help="training steps already in model.init (when its file does not say)")
    e.set_defaults(func=_release)

    v = sub.add_parser("validate", help="score weights by the fixed model-selection rule (held-out photos)")
    v.add_argument("weights", nargs="+", help="model names or .safetensors / checkpoint paths (e.g. a run's snapshots)")
    v.add_argument("--json", help="write the scores to this JSON file")
    v.add_argument("--refine", choices=("dis", "none"), default="none",
                   help="score the weights' network alone (none, default: how networks are selected) or refined "
                        "by DIS (dis: as the default model ships)")
    v.set_defaults(func=_validate)
    g.set_defaults(func=lambda args: g.print_help() or 2)


def _train(args: argparse.Namespace) -> int:
    from ..train import Trainer, load_config

    from ..train.run_folder import check_run_folder

    if args.allow_config_change and not args.resume:
        raise ValueError("--allow-config-change applies to --resume only")
    cfg = load_config(args.config, args.overrides)
    check_run_folder(cfg.out_dir, cfg, args.resume, args.overwrite, args.allow_config_change)  # before models load
    out = Trainer(cfg).run(resume=args.resume, overwrite=args.overwrite, allow_config_change=args.allow_config_change)
    print(f"run folder: {out}")
    return 0


def _cache(args: argparse.Namespace) -> int:
    from ..train import load_config
    from ..train.precompute import precompute_cache
    from ..train.media import discover_clips
    from ..train.network import build_network

    cfg = load_config(args.config, args.overrides)
    if cfg.threads > 0:
        import torch

        torch.set_num_threads(cfg.threads)
    _, backbone = build_network(cfg)
    clips = discover_clips(cfg.data.videos, cfg.data.frame_dirs, cfg.data.frame_rate)
    stats = precompute_cache(cfg, backbone, clips, batch=args.batch)
    print(f"cache {cfg.data.cache_dir}: {stats}")
    return 0


def _plot(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..train.run_log import plot_losses

    paths = [Path(p) / "metrics.csv" if Path(p).is_dir() else Path(p) for p in args.csv]
    print(plot_losses(paths, args.out, smooth=args.smooth))
    return 0


def _validate(args: argparse.Namespace) -> int:
    from .. import load
    from ..train.validate import selection_pairs, selection_scores

    pairs = selection_pairs()  # rendered once, the same for every candidate
    results = {}
    for name in args.weights:
        results[name] = selection_scores(load(name, refine=args.refine), pairs)
        r = results[name]
        print(f"{name}: score {r['score']:.3f} px (synthetic EPE {r['synthetic_epe']:.2f}, shift EPE {r['shift_epe']:.2f}, "
              f"shift <1px {100 * r['shift_within_1']:.1f} %)", flush=True)
    if args.json:
        from ..eval.resume import write_json_atomic

        write_json_atomic(args.json, results)
    best = min(results, key=lambda k: results[k]["score"])
    print(f"selected: {best}")
    return 0


def _release(args: argparse.Namespace) -> int:
    from ..train.release import release_run

    print(release_run(args.run, args.out, snapshot=args.snapshot, steps_before=args.steps_before))
    return 0
