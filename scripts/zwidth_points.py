"""Passive verdict of the Z-width protocol at chosen grid points of one source x controller (not only the
bisection's), e.g. to check that a row reported ``>= 20,000 N/m`` is passive in between too.

    python scripts/zwidth_points.py "compl. paper" --device-errors typical            # every 3rd grid point
    python scripts/zwidth_points.py encoder --controller damping --every 1

Per K (N/m, the 25-point grid of ``agents.benchmark zwidth``): energy created at the user port and its
tolerance (mJ), the ramp push's oscillation RMS and force RMSE felt vs ideal (N), the verdict.
"""

from __future__ import annotations

import argparse

from agents.benchmark.zwidth_protocol import DEFAULT_B, Rig, all_sources, available_controllers, evaluate, k_grid
from mepam_env.sim import HandParams


def main(argv=None) -> int:
    sources = all_sources()
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("source", choices=sorted(sources))
    ap.add_argument("--controller", default="zero", choices=available_controllers())
    ap.add_argument("--device-errors", default="none", choices=("none", "typical"))
    ap.add_argument("--b", type=float, default=DEFAULT_B, help="virtual damping (N s/m)")
    ap.add_argument("--every", type=int, default=3, help="every n-th point of the 25-point K grid")
    args = ap.parse_args(argv)
    if args.every < 1:
        ap.error(f"--every must be >= 1, got {args.every}")
    if not args.b >= 0.0:
        ap.error(f"--b must be >= 0 (N s/m), got {args.b}")
    rig = Rig(sources[args.source], args.controller, HandParams(), device_errors=args.device_errors)
    try:
        print("| K (N/m) | created (mJ) | tolerance (mJ) | oscillation (N) | force RMSE (N) | passive |")
        print("|---:|---:|---:|---:|---:|---|")
        for k in k_grid(25)[::args.every]:
            r = evaluate(rig, float(k), args.b)
            print(f"| {k:,.0f} | {r['created_mj']:.4f} | {r['tol_mj']:.4f} | {r['osc_rms_n']:.4f} | "
                  f"{r['force_rmse_n']:.3f} | {r['passive']} |", flush=True)
    finally:
        rig.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
