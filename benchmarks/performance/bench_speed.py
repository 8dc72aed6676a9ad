"""Speed of the default beside the network alone, OpenCV DIS and the authors' algorithm: one command, one run.

Run: ``.venv/bin/python benchmarks/performance/bench_speed.py --json benchmarks/performance/speed.json``
(options: ``--sizes 256x256 480x848 ...``, ``--rounds N``, ``--threads N``, ``--contenders ...``).

Contenders (``name: what``):
- ``default``: ``doduo.load()`` as shipped (the network at its own working size, DIS at the input size; its CNN
  encoder and transformer in bfloat16 where the CPU has it natively, ``bf16="auto"``);
- ``default-fp32``: the same in float32 throughout (``doduo.load(bf16=False)``; the default itself on a CPU
  without native bfloat16);
- ``confidence``: the default's ``predict`` (the flow with its per-pixel confidence and visibility,
  docs/confidence.md: the backward flow and the cues besides);
- ``network``: ``doduo.load(refine=None)``, the paper's method (the network at the input size under the
  pixel budget);
- ``dis``: OpenCV DIS, medium preset, on the grayscale pair (colour conversion included);
- ``authors``: the authors' algorithm as their code computes it (dense affinity, row-wise
  ``torch.quantile`` mask, dense masked softmax; ``dense_reference.py``) on the official network layout
  (DINO ViT-S/8 prior) with the reference recipe weights; only at sizes up to 480x848 (at 1280x720 its
  dense [N, N] affinity alone is 0.8 GB and it runs for minutes).

Each (contender, size) runs in a fresh process (so its peak RSS is its own): a warm-up call, then one
timed call. Rounds alternate the contenders; each one's best round is kept. Prints a markdown table
with the ratios to DIS and to the authors' algorithm, and the machine's load before and after.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SIZES = ("256x256", "480x848", "720x1280", "1080x1920", "2160x3840")
CONTENDERS = ("default", "default-fp32", "confidence", "network", "dis", "authors")
AUTHORS_MAX_PIXELS = 480 * 848
SLOW, SLOW_ONE_ROUND = ("network", "authors"), 480 * 848  # these run one round from this many pixels on


def child(kind: str, h: int, w: int, threads: int) -> dict:
    """One measurement in this process: warm-up call, timed call, peak RSS."""
    import cv2
    import torch

    torch.set_num_threads(threads)
    cv2.setNumThreads(threads)
    from bench_inference import pair_images

    src, dst = pair_images(h, w)
    if kind == "dis":
        def run():
            ga, gb = cv2.cvtColor(src, cv2.COLOR_RGB2GRAY), cv2.cvtColor(dst, cv2.COLOR_RGB2GRAY)
            return cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM).calc(ga, gb, None)
    elif kind == "authors":
        from bench_inference import recipe_net
        from dense_reference import dense_flow

        from doduo.io import normalize, to_batch

        net = recipe_net()
        a, b = normalize(to_batch(src)), normalize(to_batch(dst))
        run = lambda: dense_flow(net, a, b)  # noqa: E731
    else:
        import warnings

        import doduo

        warnings.simplefilter("ignore")  # the pixel-budget notice of the network alone at large sizes
        opts = {"network": {"refine": None}, "default-fp32": {"bf16": False}}.get(kind, {})
        model = doduo.load(**opts)
        run = (lambda: model.predict(src, dst)) if kind == "confidence" else (lambda: model.flow(src, dst))  # noqa: E731
    with torch.no_grad():
        run()
        t = time.perf_counter()
        run()
        seconds = time.perf_counter() - t
    return {"kind": kind, "size": f"{h}x{w}", "seconds": seconds,
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def measure(kind: str, size: str, threads: int) -> dict:
    """:func:`child` in a fresh process."""
    # the interpreter made absolute, not resolved (a venv's python is a link): the child runs in HERE, and a
    # relative sys.executable (python found through a relative PATH entry, e.g. PATH=.venv/bin) would not be found
    cmd = [os.path.abspath(sys.executable), str(Path(__file__).resolve()), "--child", kind, size, "--threads", str(threads)]
    out = subprocess.run(cmd, capture_output=True, text=True, cwd=HERE, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    if out.returncode:
        raise RuntimeError(f"{kind} at {size} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def table(best: dict, sizes: list[str], contenders: list[str]) -> str:
    """Markdown: seconds and peak RSS per contender and size, the default's ratios to DIS and the authors'."""
    head = "| size | " + " | ".join(f"{c} s (peak MB)" for c in contenders) + " | default / DIS | authors / default |"
    lines = [head, "|" + "---|" * (len(contenders) + 3)]
    for s in sizes:
        cells = []
        for c in contenders:
            r = best.get((c, s))
            cells.append("–" if r is None else f"{r['seconds']:.3f} ({r['peak_rss_mb']:.0f})")
        d, dis, au = best.get(("default", s)), best.get(("dis", s)), best.get(("authors", s))
        r_dis = f"{d['seconds'] / dis['seconds']:.1f}×" if d and dis else "–"
        r_au = f"{au['seconds'] / d['seconds']:.0f}×" if d and au else "–"
        lines.append(f"| {s} | " + " | ".join(cells) + f" | {r_dis} | {r_au} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--child", nargs=2, metavar=("KIND", "HxW"), help=argparse.SUPPRESS)
    ap.add_argument("--sizes", nargs="+", default=list(SIZES))
    ap.add_argument("--contenders", nargs="+", default=list(CONTENDERS), choices=CONTENDERS)
    ap.add_argument("--rounds", type=int, default=3, help="alternated rounds (the network alone and the authors' "
                                                           "algorithm run one round from 480x848 on: 20 s to minutes a call)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    if args.child:
        h, w = (int(v) for v in args.child[1].split("x"))
        print(json.dumps(child(args.child[0], h, w, args.threads)))
        return
    load_before = os.getloadavg()
    best: dict = {}
    for r in range(args.rounds):
        for size in args.sizes:
            h, w = (int(v) for v in size.split("x"))
            for c in args.contenders:
                if c == "authors" and h * w > AUTHORS_MAX_PIXELS:
                    continue
                if r > 0 and c in SLOW and h * w >= SLOW_ONE_ROUND:
                    continue  # seconds to minutes per call: one round
                res = measure(c, size, args.threads)
                print(f"round {r + 1}: {c} at {size}: {res['seconds']:.3f} s, peak {res['peak_rss_mb']:.0f} MB", flush=True)
                if (c, size) not in best or res["seconds"] < best[(c, size)]["seconds"]:
                    best[(c, size)] = res
    md = table(best, args.sizes, args.contenders)
    info = {"command": " ".join([Path(sys.argv[0]).name, *sys.argv[1:]]), "threads": args.threads,
            "machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
            "load_before": load_before, "load_after": os.getloadavg(),
            "results": [dict(v) for v in best.values()]}
    print(md)
    print(f"load average before {load_before}, after {info['load_after']}")
    if args.json:
        args.json.write_text(json.dumps(info, indent=1))
        args.json.with_suffix(".md").write_text(md + "\n")


if __name__ == "__main__":
    main()
