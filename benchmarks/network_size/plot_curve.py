"""The curve of docs/performance.md: time at 480x848 and selection score against the network's working size.

Run: ``python benchmarks/network_size/plot_curve.py benchmarks/network_size/selection.json docs/images/network_size_curve.png``
(reads what ``select_network_size.py`` wrote; nothing is measured here).
"""
from __future__ import annotations

import argparse
import json
import re

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from select_network_size import REFERENCE, SPEED_LIMIT  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("json")
    ap.add_argument("png")
    args = ap.parse_args()
    res = json.load(open(args.json))
    secs, rel = res["seconds_480x848"], res["relative"]
    fig, (ax_t, ax_s) = plt.subplots(1, 2, figsize=(10, 3.8))
    for ps, style in ((8, "o-"), (16, "s-")):
        names = sorted((n for n in rel if n.endswith(f"prior_stride {ps}")), key=lambda n: int(re.findall(r"\d+", n)[0]))
        sides = [int(re.findall(r"\d+", n)[0]) for n in names]
        label = f"prior on the {'flow grid' if ps == 8 else 'grid half as fine'} (prior_stride {ps})"
        ax_t.plot(sides, [secs[n] for n in names], style, label=label)
        ax_s.plot(sides, [rel[n] for n in names], style, label=label)
    dis = secs["dis"]
    ax_t.axhline(SPEED_LIMIT * dis, color="k", ls="--", lw=1, label=f"{SPEED_LIMIT:.0f}x OpenCV DIS")
    ax_t.axhline(secs[REFERENCE], color="gray", ls=":", lw=1, label=f"previous default ({secs[REFERENCE]:.1f} s)")
    ax_t.set_yscale("log")
    ax_t.set_xlabel("network's longer side (px)")
    ax_t.set_ylabel("seconds per 480x848 pair (2 threads)")
    ax_s.axhline(1.0, color="gray", ls=":", lw=1, label="previous default")
    ax_s.axhline(1.02, color="k", ls="--", lw=1, label="+2 % (noise)")
    ax_s.set_xlabel("network's longer side (px)")
    ax_s.set_ylabel("selection score / previous default's\n(4 sizes, 192x256 to 1080x1920; lower is better)")
    sel = res.get("selected")
    if sel:
        side = int(re.findall(r"\d+", sel)[0])
        for ax, y in ((ax_t, secs[sel]), (ax_s, rel[sel])):
            ax.plot([side], [y], "r*", ms=14, label="selected" if ax is ax_s else None, zorder=5)
    for ax in (ax_t, ax_s):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Refined default: time and accuracy against the network's working size")
    fig.tight_layout()
    fig.savefig(args.png, dpi=110)


if __name__ == "__main__":
    main()
