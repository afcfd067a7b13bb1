"""Figure of the ``device-errors`` mode: ``device_errors.png``, median (bar) and p90 (tick) handle
position error per error class, one bar per estimate, log scale."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after the backend choice)
import numpy as np  # noqa: E402

LABELS = {"encoder": "encoder + FK", "vision_none": "vision, noise-free lines",
          "vision_paper": "vision, paper 1-px noise", "vision_gauss0.3": "vision, Gaussian 0.3 px"}


def plot_errors(results: dict, path: Path, n_dev: int, n_pose: int) -> Path:
    rows = list(results)
    ests = list(LABELS)
    fig, ax = plt.subplots(figsize=(12, 5))
    w = 0.8 / len(ests)
    x = np.arange(len(rows))
    for k, est in enumerate(ests):
        med = np.array([results[r][est]["med_m"] for r in rows]) * 1e3
        p90 = np.array([results[r][est]["p90_m"] for r in rows]) * 1e3
        bars = ax.bar(x + (k - 1.5) * w, np.maximum(med, 1e-12), w, label=LABELS[est])
        ax.plot(x + (k - 1.5) * w, np.maximum(p90, 1e-12), "_", ms=10, color=bars.patches[0].get_facecolor())
    ax.set_yscale("log")
    ax.set_ylim(3e-3, 3.0)  # machine-precision bars (an estimate the class does not affect) fall below
    ax.set_xticks(x)
    ax.set_xticklabels(rows, rotation=30, ha="right")
    ax.set_ylabel("handle position error (mm)\nmedian (bar), p90 (tick); none shown: < 3e-3 mm")
    ax.set_title(f"Pose error on devices that are not the nominal model ({n_dev} devices x {n_pose} poses per row)")
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
