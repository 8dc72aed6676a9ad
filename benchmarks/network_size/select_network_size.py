"""Choose the refined default's network working size by the fixed rule (docs/training.md,
"The network's working size").

Scores every candidate (network longer side x prior stride, refined by DIS as shipped) and the
reference (today's default: the network at the input size under the pixel budget) on the selection
set at 192x256 and at the sizes users give (480x640, 720x1280, 1080x1920), times one 480x848 pair on
two threads beside OpenCV DIS, and applies the rule. Results are written after every candidate
(atomically), so a killed run resumes where it stopped.

Usage:
    python benchmarks/network_size/select_network_size.py --json benchmarks/network_size/selection.json [--timing-only]
"""
from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path
from typing import Optional

import numpy as np
import torch

import doduo
from doduo.atomic import atomic_write
from doduo.train.validate import selection_pairs, selection_scores, user_size_pairs

SIDES = (192, 256, 288, 320, 384)
PRIOR_STRIDES = (8, 16)
REFERENCE = "reference (input size, prior_stride 8)"
SPEED_LIMIT = 15.0  # x DIS at 480x848, two threads
TIMING_SIZE = (480, 848)


def candidates() -> dict[str, dict]:
    """Name -> doduo.load options; the reference first."""
    out = {REFERENCE: {}}
    for side in SIDES:
        for ps in PRIOR_STRIDES:
            out[f"max_side {side}, prior_stride {ps}"] = {"max_side": side, "prior_stride": ps}
    return out


def timing_pair() -> tuple[np.ndarray, np.ndarray]:
    """The bundled example pair (Middlebury Motorcycle, a real stereo pair) resized to 480x848."""
    import cv2
    from PIL import Image

    root = Path(__file__).resolve().parents[2] / "examples"
    a, b = (np.asarray(Image.open(root / f"motorcycle_{s}.png").convert("RGB")) for s in ("left", "right"))
    size = (TIMING_SIZE[1], TIMING_SIZE[0])
    return cv2.resize(a, size, interpolation=cv2.INTER_AREA), cv2.resize(b, size, interpolation=cv2.INTER_AREA)


def best_time(fn, rounds: int) -> float:
    """Best wall time of ``rounds`` calls after one warm-up call."""
    fn()
    best = float("inf")
    for _ in range(rounds):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def save(path: Path, results: dict) -> None:
    with atomic_write(path) as tmp:
        Path(tmp).write_text(json.dumps(results, indent=1))


def score_candidate(options: dict, sets: dict) -> dict:
    """Selection scores of ``doduo.load(**options)`` on every size of ``sets`` (size label -> pairs)."""
    model = doduo.load(**options)
    out = {}
    for label, pairs in sets.items():
        t = time.perf_counter()
        out[label] = {**selection_scores(model, pairs), "seconds": round(time.perf_counter() - t, 1)}
        print(f"  {label}: score {out[label]['score']:.3f} px ({out[label]['seconds']} s)", flush=True)
    return out


def timings(names: list[str], rounds: int = 3) -> dict[str, float]:
    """Seconds per 480x848 pair for DIS and each candidate, alternated round by round, best round kept."""
    import cv2

    torch.set_num_threads(2)
    cv2.setNumThreads(2)
    a, b = timing_pair()
    ga, gb = (cv2.cvtColor(x, cv2.COLOR_RGB2GRAY) for x in (a, b))
    models = {n: doduo.load(**candidates()[n]) for n in names}
    fns = {"dis": lambda: cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM).calc(ga, gb, None)}
    fns.update({n: (lambda m=m: m.flow(a, b)) for n, m in models.items()})
    best = {n: float("inf") for n in fns}
    for _ in range(rounds):
        for n, fn in fns.items():
            best[n] = min(best[n], best_time(fn, 1))
    return best


def decide(results: dict) -> Optional[str]:
    """The rule: among candidates within the speed gate, the lowest relative score."""
    ref = results["scores"][REFERENCE]
    eligible = {}
    for name, scores in results["scores"].items():
        if name == REFERENCE:
            continue
        rel = float(np.mean([scores[k]["score"] / ref[k]["score"] for k in ref]))
        results.setdefault("relative", {})[name] = round(rel, 4)
        t = results.get("seconds_480x848", {}).get(name)
        if t is not None and t <= SPEED_LIMIT * results["seconds_480x848"]["dis"]:
            eligible[name] = rel
    return min(eligible, key=eligible.get) if eligible else None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", required=True, type=Path)
    ap.add_argument("--timing-only", action="store_true", help="only (re)measure the 480x848 times and decide")
    args = ap.parse_args()
    results = json.loads(args.json.read_text()) if args.json.is_file() else {}
    results.setdefault("scores", {})
    results["command"] = "python benchmarks/network_size/select_network_size.py --json " + str(args.json)
    results["machine"] = f"{platform.processor() or platform.machine()}, torch {torch.__version__}"
    if not args.timing_only:
        torch.set_num_threads(2)
        sets = {"192x256": selection_pairs()}
        sets.update({f"{h}x{w}": p for (h, w), p in user_size_pairs().items()})
        for name, options in candidates().items():
            if name in results["scores"]:
                continue  # resumed
            print(name, flush=True)
            results["scores"][name] = score_candidate(options, sets)
            save(args.json, results)
    names = [n for n in candidates() if n in results["scores"]]
    results["seconds_480x848"] = {n: round(t, 4) for n, t in timings(names).items()}
    results["selected"] = decide(results)
    save(args.json, results)
    dis = results["seconds_480x848"]["dis"]
    for n in names:
        t = results["seconds_480x848"][n]
        print(f"{n}: relative {results.get('relative', {}).get(n, 1.0):.3f}, {t:.3f} s at 480x848 ({t / dis:.1f}x DIS)")
    print(f"selected: {results['selected']}")


if __name__ == "__main__":
    main()
