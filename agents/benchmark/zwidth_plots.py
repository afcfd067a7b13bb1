"""Figures of the ``zwidth`` mode (matplotlib, Agg): the largest passive K against B, one curve per
pose source, one PNG per controller x hand (``zwidth_<controller>_<hand>.png``).

Re-plot finished runs from their ``kmax.csv`` (e.g. after a change of style, or to merge runs that
were split by controller or hand) and print the Z-width target lines of their rows pooled:
``python -m agents.benchmark.zwidth_plots RESULTS_DIR [RESULTS_DIR ...] [--out DIR] [--no-plots]``.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .zwidth_protocol import K_RANGE  # noqa: E402
from .zwidth_targets import target_summary  # noqa: E402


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
    markers = "osv^D<>PXh*p"
    for (ctrl, hand), rs in groups.items():
        fig, ax = plt.subplots(figsize=(9, 5))
        for i, r in enumerate(rs):
            pts = [(b, r.get(f"kmax_{b:g}")) for b in bs if r.get(f"kmax_{b:g}") is not None]
            if not pts:
                continue
            label = r["source"] + ("" if r.get("device", "none") == "none" else f" ({r['device']} device)")
            ax.plot([p[0] for p in pts], [max(p[1], 50.0) for p in pts], marker=markers[i % len(markers)], lw=1,
                    color=plt.cm.tab20(i % 20), label=label)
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
        ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5))
        fig.tight_layout()
        p = Path(out) / f"zwidth_{ctrl}_{hand}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths


def read_kmax_csv(path: Path) -> tuple[list[dict], list[float]]:
    """The rows of a run's ``kmax.csv`` (K_max per curve as floats, missing curves left out) and its B values."""
    rows, b_values = [], set()
    with open(path, newline="") as f:
        for rec in csv.DictReader(f):
            row = {k: rec[k] for k in ("device", "source", "controller", "hand")}
            for k, v in rec.items():
                if k.startswith("kmax_") and v not in ("", None):
                    row[k] = float(v)
                    tail = k[len("kmax_"):]
                    if tail != "K T/2":
                        b_values.add(float(tail))
            rows.append(row)
    return rows, sorted(b_values)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Re-plot finished zwidth runs from their kmax.csv and print the "
                                             "Z-width target lines of their rows together")
    ap.add_argument("results", type=Path, nargs="+",
                    help="zwidth output directories (each holds a kmax.csv); their rows are pooled, e.g. runs "
                         "split by controller")
    ap.add_argument("--out", type=Path, default=None,
                    help="where to write the PNGs (default: the first results directory)")
    ap.add_argument("--no-plots", action="store_true", help="only print the target lines")
    args = ap.parse_args(argv)
    rows, b_values = [], set()
    for d in args.results:
        src = d / "kmax.csv"
        if not src.is_file():
            ap.error(f"results must be zwidth output directories with a kmax.csv, got {d}")
        r, b = read_kmax_csv(src)
        if not r:
            ap.error(f"{src} has no rows")
        rows += r
        b_values.update(b)
    for line in target_summary(rows, K_RANGE[1]):
        print(line)
    if args.no_plots:
        return 0
    from mepam_env.kinematics.home import home_pose
    from mepam_env.sim import MEPaMSim

    from .zwidth_theory import physical_damping_ns_per_m

    sim = MEPaMSim()
    b_dev = physical_damping_ns_per_m(sim, home_pose(sim.params))
    sim.close()
    out = args.out or args.results[0]
    out.mkdir(parents=True, exist_ok=True)
    for p in plot_zwidth(rows, sorted(b_values), out, b_dev):
        print(p)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
