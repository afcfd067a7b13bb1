"""Figure of the ``wall`` mode (matplotlib, Agg backend): ``wall_5000.png``, the 5,000 N/m wall's
penetration, felt vs ideal normal force and energy balance G(t) over time, one line per damping case."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after the backend choice)
import numpy as np  # noqa: E402


def plot_dynamic(traces: dict, path: Path) -> Path:
    fig, ax = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    for label, ep in traces.items():
        (line,) = ax[0].plot(ep["t"], ep["penetration_m"] * 1e3, lw=1, label=label)
        ax[1].plot(ep["t"], ep["felt_n"], lw=1, color=line.get_color(), label=f"felt, {label}")
        ax[1].plot(ep["t"], ep["ideal_n"], lw=1, ls="--", color=line.get_color(), label=f"ideal, {label}")
        ax[2].plot(np.concatenate([[0.0], ep["t"]]), ep["energy_j"] * 1e3, lw=1, color=line.get_color(), label=label)
    ax[0].set_ylabel("penetration (mm)")
    ax[1].set_ylabel("normal force (N)")
    ax[2].set_ylabel("energy balance G (mJ)\n> 0: energy created")
    ax[2].axhline(0.0, color="k", lw=0.5)
    ax[2].set_xlabel("time (s)")
    ax[0].set_title("5,000 N/m wall at 1 kHz (oracle pose), fast push 0 -> 3 N in 50 ms")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
