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


SELECTED = "max_side 256, prior_stride 16"  # the rule's first choice (selection.json)


def growing_candidates() -> dict[str, dict]:
    """Item 3's candidates (docs/training.md, "Winning back large inputs"): a network side that grows."""
    from doduo.sizing import GrowingSide

    return {f"growing L/{d} (256..512), prior_stride 16": {"max_side": GrowingSide(256, 1 / d, 512), "prior_stride": 16}
            for d in (4, 3)}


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
    every = {**candidates(), **growing_candidates()}
    models = {n: doduo.load(**every[n]) for n in names}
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
    ap.add_argument("--no-timing", action="store_true", help="with --growing: score only (time later, on a quiet machine)")
    ap.add_argument("--growing", action="store_true", help="item 3: score the growing-side candidates against the "
                                                             "selected one (results under 'growing')")
    args = ap.parse_args()
    if args.growing:
        return main_growing(args.json, score=not args.timing_only, decide_now=not args.no_timing)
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


def main_growing(path: Path, score: bool = True, decide_now: bool = True) -> None:
    """Item 3's rule: a growing candidate replaces the selected one only if both its relative score and its
    1080x1920 score are lower, within the speed gate."""
    results = json.loads(path.read_text())
    torch.set_num_threads(2)
    grow = results.setdefault("growing", {"scores": {}})
    if score:
        sets = {"192x256": selection_pairs()}
        sets.update({f"{h}x{w}": p for (h, w), p in user_size_pairs().items()})
        for name, options in growing_candidates().items():
            if name not in grow["scores"]:
                print(name, flush=True)
                grow["scores"][name] = score_candidate(options, sets)
                save(path, results)
    if not decide_now:
        return
    secs = timings([SELECTED, *growing_candidates()])
    grow["seconds_480x848"] = {n: round(t, 4) for n, t in secs.items()}
    ref, sel = results["scores"][REFERENCE], results["scores"][SELECTED]
    best, best_rel = SELECTED, results["relative"][SELECTED]
    for name, scores in grow["scores"].items():
        rel = float(np.mean([scores[k]["score"] / ref[k]["score"] for k in ref]))
        grow.setdefault("relative", {})[name] = round(rel, 4)
        fast = secs[name] <= SPEED_LIMIT * secs["dis"]
        if fast and rel < best_rel and scores["1080x1920"]["score"] < sel["1080x1920"]["score"]:
            best, best_rel = name, rel
        print(f"{name}: relative {rel:.3f}, 1080x1920 {scores['1080x1920']['score']:.2f} px, {secs[name]:.3f} s at 480x848")
    grow["selected"] = best
    save(path, results)
    print(f"selected: {best}")


if __name__ == "__main__":
    main()
