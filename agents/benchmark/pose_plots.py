"""Figures of the ``pose`` mode: the analogues of the paper's Figs 10-15 (matplotlib, Agg).

Error curves are drawn on a log scale; exact zeros (possible without noise) are
drawn at :data:`LOG_FLOOR` so the curve stays continuous. Failed estimates are
gaps in the curves and are counted in the titles.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after the backend choice)
import numpy as np  # noqa: E402

LOG_FLOOR = 1e-18
"""Zeros of an error curve are drawn here on the log axis."""

POSE_LABELS = ("x (m)", "y (m)", "z (m)", r"$\phi$ (rad)", r"$\theta$ (rad)", r"$\psi$ (rad)")


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _log_values(err: np.ndarray) -> np.ndarray:
    e = np.array(err, dtype=float)
    ok = np.isfinite(e)
    e[ok] = np.maximum(e[ok], LOG_FLOOR)
    return e


def plot_pose_vector(t, true_vec, est_vec, title: str, path: Path) -> Path:
    """Estimated ``[x, y, z, phi, theta, psi]`` (solid) and true (dashed) vs time (Figs 10, 13)."""
    fig, axes = plt.subplots(3, 2, figsize=(10, 7.5), sharex=True)
    for k, ax in enumerate(axes.T.reshape(-1)):
        ax.plot(t, est_vec[:, k], color="tab:blue", lw=2.0, label="estimated")
        ax.plot(t, true_vec[:, k], color="black", lw=1.0, ls="--", label="true")
        ax.set_ylabel(POSE_LABELS[k])
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    axes[0, 0].legend(loc="best", fontsize=8)
    fig.suptitle(title)
    return _save(fig, path)


def plot_error(t, err, ylabel: str, title: str, path: Path) -> Path:
    """One error norm vs time on a log scale (Figs 11, 12, 14, 15)."""
    fig, ax = plt.subplots(figsize=(8, 3.8))
    ax.semilogy(t, _log_values(err), lw=1.0)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3, which="both")
    return _save(fig, path)


def plot_overview(t, curves: list[tuple[str, np.ndarray, np.ndarray]], path: Path) -> Path:
    """Position and orientation error of every noise model: ``curves = [(label, pos_err, ori_err)]``."""
    fig, (ax_p, ax_o) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for label, pos, ori in curves:
        ax_p.semilogy(t, _log_values(pos), lw=0.9, label=label)
        ax_o.semilogy(t, _log_values(ori), lw=0.9, label=label)
    ax_p.set_ylabel(r"$\|p_{est} - p_{true}\|$ (m)")
    ax_o.set_ylabel("orientation error (rad)")
    ax_o.set_xlabel("t (s)")
    for ax in (ax_p, ax_o):
        ax.grid(alpha=0.3, which="both")
        ax.legend(loc="best", fontsize=8, ncol=2)
    ax_p.set_title("Pose-estimation error along the paper's trajectory, all noise models")
    return _save(fig, path)
