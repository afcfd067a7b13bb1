"""Figures of the ``estimator`` mode (matplotlib, Agg): observability maps, filter tracking."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after the backend choice)
import numpy as np  # noqa: E402
from matplotlib.colors import LogNorm  # noqa: E402


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path


def plot_observability(maps, field: str, path: Path) -> Path:
    """One map per camera (rows) and height (columns) of ``field`` of the ObservabilityMaps
    (``centroid_std_m`` or ``orientation_std_rad``), one shared log colour scale."""
    unit, what = ("mm", "centroid position") if field == "centroid_std_m" else ("mrad", "orientation")
    nz = len(maps[0][1].z_m)
    fig, axes = plt.subplots(len(maps), nz, figsize=(3.0 * nz + 1.2, 2.8 * len(maps)), squeeze=False,
                             constrained_layout=True)
    vals = np.concatenate([getattr(m, field).ravel() for _, m in maps]) * 1e3
    vals = vals[np.isfinite(vals)]
    norm = LogNorm(vmin=vals.min(), vmax=vals.max())
    for r, (name, m) in enumerate(maps):
        for k, z in enumerate(m.z_m):
            ax = axes[r, k]
            img = ax.pcolormesh(m.x_m * 1e3, m.y_m * 1e3, getattr(m, field)[k] * 1e3, norm=norm, cmap="viridis",
                                shading="nearest")
            ax.plot(0.0, 0.0, "w+", ms=6)
            ax.set_aspect("equal")
            ax.tick_params(labelsize=7)
            if r == 0:
                ax.set_title(f"centroid z = {z * 1e3:.0f} mm", fontsize=9)
            if r == len(maps) - 1:
                ax.set_xlabel("centroid x0 (mm)", fontsize=8)
            if k == 0:
                ax.set_ylabel(f"{name}\ncentroid y0 (mm)", fontsize=8)
    fig.colorbar(img, ax=axes, label=f"CRLB sqrt(trace), {what} ({unit}), sigma = {maps[0][1].sigma_px:g} px",
                 shrink=0.6)
    fig.suptitle(f"Observability of the {what} (home orientation; + device axis; white: unreachable or "
                 "legs out of view)", fontsize=10)
    return _save(fig, path)


def plot_filter_tracking(t, true_x, runs, path: Path, zoom_s: float = 0.25) -> Path:
    """Running RMS (100 ms) of the position error for each estimate, and a zoom on x of B_1
    (truth ``true_x``)."""
    fig, (a0, a1) = plt.subplots(2, 1, figsize=(10, 7))
    win = np.ones(100) / 100.0
    for r in runs:
        rms = np.sqrt(np.convolve(np.asarray(r.pos_err) ** 2, win, mode="same"))
        a0.semilogy(t, np.maximum(rms, 1e-12), lw=0.9, label=f"{r.label} (RMSE {r.pos_rmse_m:.1e} m)")
    a0.set_xlabel("t (s)")
    a0.set_ylabel(r"running RMS of $\|p - p_{true}\|$ (m)")
    a0.legend(fontsize=7, loc="upper right")
    a0.set_title("Position error of B_1 at the 1 kHz control rate (100 ms running RMS)")
    t0 = t[len(t) // 2]
    sel = (t >= t0) & (t <= t0 + zoom_s)
    for r in runs:
        a1.plot(t[sel], np.array([p.position[0] for p, s in zip(r.poses, sel) if s]) * 1e3, lw=0.9, label=r.label)
    a1.plot(t[sel], np.asarray(true_x)[sel] * 1e3, "k--", lw=1.0, label="truth")
    a1.set_xlabel("t (s)")
    a1.set_ylabel("x of B_1 (mm)")
    a1.legend(fontsize=7)
    a1.set_title(f"Zoom ({zoom_s * 1e3:.0f} ms): camera frames held vs filtered")
    fig.tight_layout()
    return _save(fig, path)
