"""Inference benchmark: time, peak memory, FLOPs and machine-efficiency per resolution.

Run: ``.venv/bin/python benchmarks/performance/bench_inference.py [--sizes 256x256 480x848 1088x1920] [--out benchmarks/performance/performance_results.json]``

Each measurement runs in a fresh subprocess so its peak RSS is its own. Weights: the reference
recipe in the official layout (DINO ViT-S/8 prior, as the authors' network), so the figures are
comparable with the authors' code. Prints a markdown table.
"""
from __future__ import annotations

import argparse
import json
import math
import platform
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def recipe_net():
    """The official network layout with the reference recipe weights (tests/conftest.py)."""
    from doduo.backbones.vit import build_dino_vits8
    from doduo.models.doduo_net import DoduoNet

    sys.path.insert(0, str(HERE.parents[1] / "tests"))
    from conftest import recipe_state_dict

    net = DoduoNet(build_dino_vits8())
    net.load_state_dict(recipe_state_dict(0))
    return net.eval()


def matmul_peak(dtype_name: str, n: int = 2048, reps: int = 5) -> float:
    """Best GFLOP/s of an n x n x n matmul."""
    import torch

    dt = getattr(torch, dtype_name)
    a, b = torch.randn(n, n).to(dt), torch.randn(n, n).to(dt)
    a @ b
    best = math.inf
    for _ in range(reps):
        t = time.perf_counter()
        a @ b
        best = min(best, time.perf_counter() - t)
    return 2 * n ** 3 / best / 1e9


def pair_images(h: int, w: int):
    import numpy as np
    from skimage import data, transform

    img = transform.resize(data.astronaut(), (h + 24, w + 24), anti_aliasing=True)
    src = img[:h, :w]
    dst = img[9 : 9 + h, 13 : 13 + w]  # known shift (13, 9) px
    return (src * 255).round().astype(np.uint8), (dst * 255).round().astype(np.uint8)


def vit_attention_kernel(h: int, w: int, rounds: int = 3) -> dict:
    """The ViT-S/8 global attention alone, as the model calls it, for two images of h x w.

    Times one ``scaled_dot_product_attention`` layer on q, k, v in the model's strided layout
    ([2, 6, N, 64], N = 1 + (h/8)(w/8)), fp32 and bf16, each right after a matmul-peak
    measurement of its dtype, ``rounds`` times. The host's speed drifts, so what is kept is the
    median of the back-to-back ratios: the kernel's throughput as a share of the matmul peak
    (``fp32_of_peak``, ``bf16_of_peak``) and the bf16 / fp32 peak ratio.
    """
    import torch
    import torch.nn.functional as F
    from torch.utils.flop_counter import sdpa_flop_count

    n, heads, d, layers = 1 + (h // 8) * (w // 8), 6, 64, 12
    shape = (2, heads, n, d)  # [B, h, N, d]
    flop = sdpa_flop_count(shape, shape, shape) / 1e9  # GFLOP of one layer
    out: dict = {"tokens": n, "gflop": layers * flop}
    peaks: dict[str, list[float]] = {}
    for dt in (torch.float32, torch.bfloat16):
        name = str(dt)[6:]
        qkv = torch.randn(2, n, 3, heads, d).to(dt)  # [B, N, 3, h, d], as Attention.split_qkv
        q, k, v = qkv.permute(2, 0, 3, 1, 4).unbind(0)  # each [B, h, N, d], strided
        F.scaled_dot_product_attention(q, k, v)  # warm-up
        times, ratios, peaks[name] = [], [], []
        for _ in range(rounds):
            peaks[name].append(matmul_peak(name, reps=3))
            t = time.perf_counter()
            F.scaled_dot_product_attention(q, k, v)
            times.append(time.perf_counter() - t)
            ratios.append(flop / times[-1] / peaks[name][-1])
        out[f"{name}_s"] = layers * min(times)
        out[f"{name}_matmul_gflops"] = statistics.median(peaks[name])
        out[f"{name}_of_peak"] = statistics.median(ratios)
    out["bf16_over_fp32_peak"] = statistics.median(b / a for a, b in zip(peaks["float32"], peaks["bfloat16"]))
    return out


def child(kind: str, h: int, w: int, repeats: int, bf16: bool) -> dict:
    """Run one measurement in this process and return figures."""
    import torch

    if kind == "attention":
        return {"kind": kind, "size": f"{h}x{w}", **vit_attention_kernel(h, w)}
    from torch.utils.flop_counter import FlopCounterMode, sdpa_flop_count

    from doduo.io import normalize, to_batch
    from doduo.model import DoduoModel

    torch.set_num_threads(int(torch.get_num_threads()))
    net = recipe_net()
    model = DoduoModel(net, bf16=bf16)
    src, dst = pair_images(h, w)
    a, b = normalize(to_batch(src)), normalize(to_batch(dst))
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    out: dict = {"kind": kind, "size": f"{h}x{w}", "bf16": bf16}
    if kind == "dense":
        sys.path.insert(0, str(HERE))
        from dense_reference import dense_flow

        run = lambda: dense_flow(net, a, b)  # noqa: E731
    elif kind == "reuse":
        frames = [dst] * 32
        pts = [[x, y] for y in range(8, h, 32) for x in range(8, w, 32)]

        def run():
            return list(model.match_frames(src, frames, pts))

        def run_pairs():  # the same sparse query path, without reuse
            return [model.match(src, f, pts) for f in frames]
    else:
        run = lambda: model.flow(src, dst)  # noqa: E731
    times, pair_times = [], []
    with torch.no_grad():
        for _ in range(repeats):
            t = time.perf_counter()
            result = run()
            times.append(time.perf_counter() - t)
            if kind == "reuse":  # interleaved with the reuse runs, so drift hits both alike
                t = time.perf_counter()
                run_pairs()
                pair_times.append(time.perf_counter() - t)
        if kind == "reuse":
            out["independent_s"] = min(pair_times)
        if kind in ("fast", "dense") and repeats:
            out["flow_path"] = str(HERE / f".flow_{kind}_{h}x{w}_{int(bf16)}.pt")
            torch.save(result, out["flow_path"])
            if kind == "fast":
                # torch's counter has no formula for the CPU flash-attention kernel: count it as SDPA
                cpu_sdpa = {torch.ops.aten._scaled_dot_product_flash_attention_for_cpu:
                            lambda q, k, v, *a, out_shape=None, **kw: sdpa_flop_count(q, k, v)}
                with FlopCounterMode(display=False, custom_mapping=cpu_sdpa) as fc:
                    model.flow(src, dst)
                out["gflop"] = fc.get_total_flops() / 1e9
    # the peak this figure is compared with, measured right after it (a shared host's speed drifts)
    out["matmul_gflops"] = matmul_peak("bfloat16" if bf16 else "float32")
    out.update(min_s=min(times), median_s=statistics.median(times),
               peak_rss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, model_rss_mb=rss0)
    return out


def bf16_accuracy(model_name: str, size=(480, 720)) -> dict:
    """Agreement of bf16 with fp32 flow for a real model on a real pair (Middlebury Motorcycle)."""
    from skimage import data

    import doduo

    left, right, _ = data.stereo_motorcycle()
    fp32 = doduo.load(model_name, resolution=size)
    bf16 = doduo.load(model_name, resolution=size, bf16=True)
    a = fp32.flow(left, right)
    t = time.perf_counter()
    b = bf16.flow(left, right)
    d = (a - b).norm(dim=1)
    return {"model": model_name, "size": f"{size[0]}x{size[1]}", "within_0.5px": float((d < 0.5).float().mean()),
            "within_1px": float((d < 1).float().mean()), "median_diff_px": float(d.median()), "bf16_s": time.perf_counter() - t}


def candidate_sensitivity(model_name: str = "doduo", size=(480, 720), noise=(1e-4, 1e-3, 2.0 ** -8)) -> dict:
    """How far the flow moves when the semantic tokens move: the bound on any bf16 prior.

    On the Motorcycle pair at ``size``: (1) the relative RMS difference between bf16-autocast and
    fp32 tokens; (2) the share of pixels within 1 px / 0.5 px of the fp32 flow when the fp32
    tokens get Gaussian noise of relative RMS ``eps`` (2^-8 is bf16's unit round-off), with the
    flow network itself in fp32. Only the candidate sets change, so this isolates the semantic mask.
    """
    import torch
    from skimage import data

    import doduo
    from doduo.io import normalize, to_pair

    left, right, _ = data.stereo_motorcycle()
    model = doduo.load(model_name, resolution=size, refine=None)  # the network itself: its .net
    net = model.net
    a, b = to_pair(left, right)
    x = normalize(torch.cat([model._resize(a, size), model._resize(b, size)], 0))  # [2, 3, H, W]
    with torch.no_grad():
        sem = net.semantic(x)  # [2, h*w, C']
        with torch.autocast("cpu", dtype=torch.bfloat16):
            sem_bf16 = net.semantic(x).float()
        ref = net(x[:1], x[1:], sem[:1], sem[1:]).flow  # [1, 2, H, W]

        def rel(t: torch.Tensor) -> float:
            return float((t - sem).pow(2).mean().sqrt() / sem.pow(2).mean().sqrt())

        def agreement(tokens: torch.Tensor) -> dict:
            d = (net(x[:1], x[1:], tokens[:1], tokens[1:]).flow - ref).norm(dim=1)
            return {"within_1px": float((d < 1).float().mean()), "within_0.5px": float((d < 0.5).float().mean())}

        out = {"model": model_name, "size": f"{size[0]}x{size[1]}",
               "bf16_tokens": {"relative_rms": rel(sem_bf16), **agreement(sem_bf16)}, "noise": []}
        g = torch.Generator().manual_seed(0)
        for eps in noise:
            noisy = sem + eps * sem.pow(2).mean().sqrt() * torch.randn(sem.shape, generator=g)
            out["noise"].append({"relative_rms": rel(noisy), **agreement(noisy)})
    return out


def spawn(kind: str, h: int, w: int, repeats: int, bf16: bool = False, timeout: float = 1800) -> dict:
    cmd = [sys.executable, __file__, "--child", kind, str(h), str(w), str(repeats), str(int(bf16))]
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"kind": kind, "size": f"{h}x{w}", "error": f"timeout {timeout}s"}
    if res.returncode != 0:
        return {"kind": kind, "size": f"{h}x{w}", "error": (res.stderr.strip().splitlines() or ["?"])[-1]}
    return json.loads(res.stdout.strip().splitlines()[-1])


def attention_bounds(att: dict, fast: dict) -> dict:
    """Ceilings the attention kernel sets, from ratios only (robust to a drifting host).

    ``fp32_max_efficiency``: the share of the fp32 matmul peak the whole pair could reach if every
    operation other than the ViT attention ran at that peak. ``bf16_max_speedup``: bf16 attention +
    everything else at the bf16 peak, against the fp32 pair at the efficiency it was measured at.
    """
    if "float32_of_peak" not in att or "gflop" not in fast or not fast.get("fp32_efficiency"):
        return att
    total, attn = fast["gflop"], att["gflop"]
    rest = total - attn  # GFLOP outside the ViT attention
    fp32_work = attn / att["float32_of_peak"] + rest  # fp32 time x peak at the ceiling
    bf16_work = attn / att["bfloat16_of_peak"] + rest
    return {**att, "fp32_max_efficiency": total / fp32_work,
            "bf16_max_speedup": att["bf16_over_fp32_peak"] * total / (fast["fp32_efficiency"] * bf16_work)}


def flow_agreement(a_path: str, b_path: str) -> dict:
    import torch

    a, b = torch.load(a_path, weights_only=True), torch.load(b_path, weights_only=True)
    d = (a - b).norm(dim=1)  # [B, H, W] end-point difference
    return {"max_abs_px": float((a - b).abs().max()), "within_0.5px": float((d < 0.5).float().mean()),
            "within_1px": float((d < 1).float().mean())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", nargs="+", default=["256x256", "480x848", "1088x1920"])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--dense-max-cells", type=int, default=7000, help="skip the dense reference above this many 1/8 cells")
    ap.add_argument("--accuracy-models", nargs="*", default=["doduo", "dinov2-softargmax"],
                    help="real models whose bf16 flow is compared with fp32 on the Motorcycle pair")
    ap.add_argument("--out", default=None, help="write all figures as JSON here")
    ap.add_argument("--render", metavar="JSON", help="print the tables of a saved report (derived figures recomputed)")
    ap.add_argument("--child", nargs=5, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.render:
        report = json.loads(Path(args.render).read_text())
        for row in report["rows"]:
            row["attention_kernel"] = attention_bounds(row.get("attention_kernel", {}), row["fp32"])
        print(render_markdown(report))
        return
    if args.child:
        kind, h, w, reps, bf = args.child
        print(json.dumps(child(kind, int(h), int(w), int(reps), bool(int(bf)))))
        return
    import torch

    machine = {"cpu": platform.processor() or platform.machine(), "threads": torch.get_num_threads(),
               "torch": torch.__version__, "fp32_matmul_gflops": matmul_peak("float32"),
               "bf16_matmul_gflops": matmul_peak("bfloat16")}
    try:
        machine["cpu"] = next(l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name"))
    except (OSError, StopIteration):
        pass
    rows = []
    for size in args.sizes:
        h, w = (int(v) for v in size.split("x"))
        reps = 1 if h * w > 600_000 else args.repeats
        fast = spawn("fast", h, w, reps)
        fast["fp32_efficiency"] = fast.get("gflop", 0) / fast["min_s"] / fast["matmul_gflops"] if "min_s" in fast else None
        bf = spawn("fast", h, w, reps, bf16=True)
        row = {"size": size, "fp32": fast, "bf16": bf, "attention_kernel": attention_bounds(spawn("attention", h, w, 0), fast)}
        if "flow_path" in fast and "flow_path" in bf:
            row["bf16_vs_fp32"] = flow_agreement(fast["flow_path"], bf["flow_path"])
            bf["bf16_efficiency"] = fast.get("gflop", 0) / bf["min_s"] / bf["matmul_gflops"]
        if (h // 8) * (w // 8) <= args.dense_max_cells:
            dense = spawn("dense", h, w, 1)
            row["dense"] = dense
            if "flow_path" in dense and "flow_path" in fast:
                row["fast_vs_dense"] = flow_agreement(fast["flow_path"], dense["flow_path"])
        rows.append(row)
        print(json.dumps(row), flush=True)
    reuse = spawn("reuse", 256, 256, args.repeats)
    try:
        sensitivity = candidate_sensitivity()
    except Exception as exc:  # the default weights or the pair are missing
        sensitivity = {"error": str(exc)}
    accuracy = []
    for name in args.accuracy_models:
        try:
            accuracy.append(bf16_accuracy(name))
        except Exception as exc:  # a model whose weights are missing here
            accuracy.append({"model": name, "error": str(exc)})
    report = {"machine": machine, "rows": rows, "reuse_256x256_32_frames": reuse, "bf16_accuracy": accuracy,
              "candidate_sensitivity": sensitivity}
    for p in HERE.glob(".flow_*.pt"):
        p.unlink()
    if args.out:
        Path(args.out).write_text(json.dumps(report, indent=2))
    print(render_markdown(report))


def render_markdown(r: dict) -> str:
    m = r["machine"]
    lines = [f"Machine: {m['cpu']}, {m['threads']} threads, torch {m['torch']}; measured matmul peak "
             f"{m['fp32_matmul_gflops']:.0f} GFLOP/s fp32, {m['bf16_matmul_gflops']:.0f} GFLOP/s bf16.", "",
             "| size | fp32 s/pair (min / median) | fp32 peak RSS | GFLOP | fp32 eff. | bf16 s/pair | bf16 speed-up | bf16 within 1 px / 0.5 px | dense s/pair | dense peak RSS | max diff vs dense |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for row in r["rows"]:
        f, b, d = row["fp32"], row["bf16"], row.get("dense", {})
        def s(x, k, fmt="{:.2f}"):
            return fmt.format(x[k]) if k in x and x[k] is not None else x.get("error", "–")
        agree = row.get("bf16_vs_fp32", {})
        fd = row.get("fast_vs_dense", {})
        lines.append(
            f"| {row['size']} | {s(f, 'min_s')} / {s(f, 'median_s')} | {s(f, 'peak_rss_mb', '{:.0f} MB')} | {s(f, 'gflop', '{:.0f}')} | "
            f"{s(f, 'fp32_efficiency', '{:.0%}')} | {s(b, 'min_s')} | "
            f"{(f['min_s'] / b['min_s']) if 'min_s' in f and 'min_s' in b else float('nan'):.1f}x | "
            f"{agree.get('within_1px', float('nan')):.2%} / {agree.get('within_0.5px', float('nan')):.2%} | "
            f"{s(d, 'min_s') if d else 'skipped'} | {s(d, 'peak_rss_mb', '{:.0f} MB') if d else '–'} | "
            f"{fd.get('max_abs_px', float('nan')):.1e} px |")
    lines += ["", "ViT attention kernel alone (same process, its own matmul peaks) and the ceilings it sets:", "",
              "| size | tokens | attention GFLOP (share) | fp32 kernel: s x 12, of fp32 peak | bf16 kernel: s x 12, of bf16 peak | "
              "max fp32 eff. | max bf16 speed-up |",
              "|---|---|---|---|---|---|---|"]
    for row in r["rows"]:
        a = row.get("attention_kernel", {})
        if "fp32_max_efficiency" in a:
            lines.append(f"| {row['size']} | {a['tokens']} | {a['gflop']:.0f} ({a['gflop'] / row['fp32']['gflop']:.0%}) | "
                         f"{a['float32_s']:.2f} s, {a['float32_of_peak']:.0%} | {a['bfloat16_s']:.2f} s, {a['bfloat16_of_peak']:.0%} | "
                         f"{a['fp32_max_efficiency']:.0%} | {a['bf16_max_speedup']:.1f}x |")
    u = r["reuse_256x256_32_frames"]
    if "min_s" in u:
        lines += ["", f"Reuse path, 256x256, one query frame vs 32 targets: {u['min_s']:.1f} s via `match_frames` vs "
                      f"{u['independent_s']:.1f} s for 32 independent `match()` pairs ({u['min_s'] / u['independent_s']:.0%})."]
    acc = [a for a in r.get("bf16_accuracy", []) if "within_1px" in a]
    if acc:
        lines += ["", "bf16 vs fp32 on a real pair (Middlebury Motorcycle at " + acc[0]["size"] + "):", "",
                  "| model | within 1 px | within 0.5 px | median difference |", "|---|---|---|---|"]
        lines += [f"| {a['model']} | {a['within_1px']:.2%} | {a['within_0.5px']:.2%} | {a['median_diff_px']:.3f} px |" for a in acc]
    c = r.get("candidate_sensitivity", {})
    if "bf16_tokens" in c:
        lines += ["", f"Candidate-set sensitivity ({c['model']}, Motorcycle at {c['size']}, flow network fp32):", "",
                  "| semantic tokens | relative RMS change | within 1 px | within 0.5 px |", "|---|---|---|---|",
                  (f"| bf16 autocast | {c['bf16_tokens']['relative_rms']:.2e} | {c['bf16_tokens']['within_1px']:.2%} | "
                   f"{c['bf16_tokens']['within_0.5px']:.2%} |")]
        lines += [f"| fp32 + Gaussian noise | {n['relative_rms']:.2e} | {n['within_1px']:.2%} | {n['within_0.5px']:.2%} |"
                  for n in c["noise"]]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
