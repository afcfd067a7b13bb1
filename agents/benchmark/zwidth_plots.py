"""Figures of the ``zwidth`` mode (matplotlib, Agg): the largest passive K against B, one curve per
pose source, one PNG per controller x hand (``zwidth_<controller>_<hand>.png``)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def plot_zwidth(rows: list[dict], b_values: list[float], out: Path, b_device_ns_per_m: float | None = None,
                delay_s: float = 1e-3) -> list[Path]:
    """One PNG per controller x hand; with ``b_device_ns_per_m`` also the theory ``(b + B) / d``
    of :mod:`.zwidth_theory` (zero residual, exact pose) as a dashed line."""
    import numpy as np

    paths = []
    groups: dict[tuple, list] = {}
    for r in rows:
        groups.setdefault((r["controller"], r["hand"]), []).append(r)
    bs = sorted(b_values)
    for (ctrl, hand), rs in groups.items():
        fig, ax = plt.subplots(figsize=(7, 5))
        for r in rs:
            pts = [(b, r.get(f"kmax_{b:g}")) for b in bs if r.get(f"kmax_{b:g}") is not None]
            if not pts:
                continue
            label = r["source"] + ("" if r.get("device", "none") == "none" else f" ({r['device']} device)")
            ax.plot([p[0] for p in pts], [max(p[1], 50.0) for p in pts], marker="o", lw=1, label=label)
        if b_device_ns_per_m is not None and ctrl == "zero":
            bb = np.linspace(0.0, 20.0, 41)
            ax.plot(bb, (b_device_ns_per_m + bb) / delay_s, "k--", lw=1,
                    label=f"theory (b + B) / T, b = {b_device_ns_per_m:.2f} N s/m")
        ax.set_xlim(-0.5, 20.5)
        ax.set_yscale("log")
        ax.set_ylim(50.0, 3e4)
        ax.set_xlabel("virtual damping B (N s/m)")
        ax.set_ylabel("largest passive stiffness K (N/m)\n(50 = below the grid's 100)")
        ax.set_title(f"Z-width at the user port: controller {ctrl}, {hand} hand")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
        fig.tight_layout()
        p = Path(out) / f"zwidth_{ctrl}_{hand}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths
