"""Figure of the ``calibration`` mode: encoder + FK error per device, before and after calibration."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after the backend choice)
import numpy as np  # noqa: E402


def plot_before_after(per: dict, path: Path) -> Path:
    panels = [(case, s, lst) for case, res in per.items() for s, lst in res.items() if lst]
    fig, axes = plt.subplots(1, len(panels), figsize=(3.2 * len(panels), 4), squeeze=False, sharey=True)
    for ax, (case, s, lst) in zip(axes[0], panels):
        b = np.array([d["before_m"] for d in lst]) * 1e3
        a = np.array([d["after_m"] for d in lst]) * 1e3
        x = np.arange(len(lst))
        ax.semilogy(x, b, "o", label="before (nominal model)")
        ax.semilogy(x, np.maximum(a, 1e-9), "s", label="after (calibrated)")
        ax.set_title(f"{case}, lines: {s}", fontsize=9)
        ax.set_xlabel("device")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("encoder + FK handle error, median over test poses (mm)")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
