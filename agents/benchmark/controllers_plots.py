"""Figures of the ``controllers`` mode (matplotlib, Agg backend).

* ``wrench_tracking.png``: felt vs ideal vertical force over one episode per pose source
  (the episodes flagged ``keep``: wall task, ramp profile, seed 0, when in the grid), one line
  per controller;
* ``estimation_error_box.png``: box plots of the pose-estimation error (position mm,
  rotation deg) per source, pooled over all episodes (~200 samples each), log scale, whiskers at
  the 1st and 99th percentiles: round-off-level errors (< 1e-9 mm or deg: the estimate is exact
  from the calibrated reset until the first camera frame) are left out, and sources whose error
  is that small throughout (oracle) are listed in the title instead;
* ``force_rmse.png``: force RMSE per source, one bar per controller.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np


EXACT = 1e-9
"""Errors below this (mm, deg) are round-off: left out of the log-scale box plots."""


def _plt():
    # Lazy: agents.benchmark.controllers imports this module, and so does every --workers process
    # (spawn), which never plots; importing matplotlib costs ~1-3 s there.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_tracking(episodes: list[dict], sources: list[str], path: Path) -> Path | None:
    kept = [e for e in episodes if "trace" in e]
    if not kept:
        return None
    plt = _plt()
    srcs = [s for s in sources if any(e["source"] == s for e in kept)]
    fig, axes = plt.subplots(len(srcs), 1, figsize=(9, 2.2 * len(srcs) + 0.6), sharex=True, squeeze=False)
    for ax, src in zip(axes[:, 0], srcs):
        eps = [e for e in kept if e["source"] == src]
        tr0 = eps[0]["trace"]
        ax.plot(tr0["t"], tr0["ideal"][:, 2], "k--", lw=1, label=f"ideal ({eps[0]['controller']})")
        for e in eps:
            ax.plot(e["trace"]["t"], e["trace"]["felt"][:, 2], lw=0.9, label=f"felt, {e['controller']}")
        ax.set_ylabel("F_z (N)")
        ax.set_title(f"{src}: {eps[0]['task']} / {eps[0]['profile']} / seed {eps[0]['seed']}", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=4, loc="upper left")
    axes[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_estimation_box(episodes: list[dict], sources: list[str], path: Path) -> Path | None:
    pos, rot = defaultdict(list), defaultdict(list)
    for e in episodes:
        pos[e["source"]].append(e["est_sample_mm"])
        rot[e["source"]].append(e["est_sample_deg"])
    srcs = [s for s in sources if s in pos]
    shown = [s for s in srcs if np.concatenate(pos[s]).max() > EXACT]
    zero = [s for s in srcs if s not in shown]
    if not shown:
        return None
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    for a, data, label in ((ax[0], pos, "position error of B_1 (mm)"), (ax[1], rot, "rotation error (deg)")):
        vals = [v[v > EXACT] for v in (np.concatenate(data[s]) for s in shown)]
        a.boxplot(vals, whis=(1, 99), showfliers=False)
        a.set_xticks(range(1, len(shown) + 1), shown, rotation=30, ha="right", fontsize=8)
        a.set_yscale("log")
        a.set_ylabel(label)
        a.grid(alpha=0.3, axis="y")
    title = "pose-estimation error per source (all episodes; whiskers: 1st-99th percentiles)"
    if zero:
        title += f"\nexact throughout (< {EXACT:g}): {', '.join(zero)}"
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_rmse_bars(episodes: list[dict], sources: list[str], path: Path) -> Path | None:
    sq, n = defaultdict(float), defaultdict(int)
    for e in episodes:
        sq[(e["source"], e["controller"])] += e["f_sq"]
        n[(e["source"], e["controller"])] += e["steps"]
    if not n:
        return None
    ctrls = list(dict.fromkeys(c for _, c in n))
    srcs = [s for s in sources if any((s, c) in n for c in ctrls)]
    plt = _plt()
    fig, ax = plt.subplots(figsize=(max(6, 1.3 * len(srcs)), 4))
    w = 0.8 / len(ctrls)
    for k, c in enumerate(ctrls):
        y = [np.sqrt(sq[(s, c)] / n[(s, c)]) if n[(s, c)] else np.nan for s in srcs]
        ax.bar(np.arange(len(srcs)) + (k - (len(ctrls) - 1) / 2) * w, y, w, label=c)
    ax.set_xticks(range(len(srcs)), srcs, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("felt vs ideal force RMSE (N)")
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def make_plots(episodes: list[dict], sources: list[str], out: Path) -> list[Path]:
    """All figures into ``out``; returns the paths written."""
    paths = [plot_tracking(episodes, sources, out / "wrench_tracking.png"),
             plot_estimation_box(episodes, sources, out / "estimation_error_box.png"),
             plot_rmse_bars(episodes, sources, out / "force_rmse.png")]
    return [p for p in paths if p is not None]
