"""``zwidth`` mode: the passive region in the (virtual stiffness K, virtual damping B) plane.

Z-width (Colgate and Brown, 1994; DESIGN.md section 8), measured at the user port: for each
pose source x controller x hand impedance, the largest wall stiffness K that the loop renders
passively at a given virtual damping B. Derivation of the theoretical boundary, the measured
tables and the commands: ``docs/zwidth.md``.

Standard protocol (:class:`Protocol`, one point = one (K, B) pair, two episodes)
-------------------------------------------------------------------------------
A floor (:class:`~mepam_env.haptics.PlaneWall`, normal +z, stiffness K, damping B) ``gap_m``
(1 mm) below the start centroid (home pose, no reset noise, seed 0); zero residual unless the
controller says otherwise; the scripted hand (:class:`~mepam_env.haptics.profiles.PushIntoWall`,
down) pushes with ``F = min(3 N, K x 3 mm)`` (soft walls are not pushed deeper than 3 mm):

* **tap**: 0 -> F in 20 ms from t = 0.05 s, held 0.15 s, released; 0.6 s episode (a fast
  contact that rings and a release that returns the stored energy);
* **ramp push**: 0 -> F over 0.3 s from t = 0.05 s, held 0.35 s, released; 1.0 s episode.

Passive = in both episodes (a) the energy created at the user port,
``max(0, -min_t E(t))`` of ``info["energy_user_port_j"]``, is at most 2 % of the energy the push
stores, ``F^2 / 2K`` (at least 1 uJ; 4.5 uJ at 20 kN/m, 9 uJ at 100 N/m), (b) no sustained
oscillation: the RMS of the felt normal force about its mean over the last ``osc_window_s``
(0.1 s) of the ramp push's hold is at most 5 % of F, and (c) the episode was not terminated.
Oscillation RMS and energy are reported. The theory check (``tests/test_passivity.py``,
:mod:`.zwidth_theory`) uses a third episode, ``cycle`` (see :meth:`Protocol.episodes`).

Sweep: K on a log grid from 100 to 20,000 N/m (``--k-points``, 25 points: ratio 1.25 between
neighbours; ``--quick`` 9 points, ratio 1.94), searched by bisection on the grid index (the
passive set is taken to be ``K <= K_max``: 5-7 evaluations per curve instead of 25); B from
``--b-values`` (default 0, 1, 2, 5, 10, 20 N s/m) and the tied case ``B = K T / 2``.
Passivity controllers (the env's ``passivity_control`` when it exists) make every K passive by
adding damping: for them the table reports the transparency (force RMSE of the ramp push, felt
vs ideal) at each K of a coarse grid and at :data:`~.zwidth_protocol.ENCODER_BOUNDARY_K` (where the
encoder source stops being passive without them; the encoder row is evaluated there as the
reference). ``--device-errors none typical`` runs every selected row on the typical device of
seed 0 as well (the rows that read the encoders, :data:`~.zwidth_protocol.ENCODER_SOURCES`, are
trivially the encoder's without device errors, so only their typical rows say something). The
Z-width target (best vision-only row against the encoder's, per device setting and hand,
:func:`target_summary`) is printed at the end.

Outputs (``--out``, default ``results/zwidth``): ``zwidth.csv`` (every evaluated point),
``kmax.{md,csv}`` (largest passive K at the default B = 2 N s/m and at B = K T / 2 per source,
controller, hand), ``transparency.md``, ``ramp_push.{md,csv}`` (the controllers benchmark's ramp
push, seed 5, per source and controller: energy created at the user port, force RMSE), ``zwidth_<controller>_<hand>.png``
(:mod:`.zwidth_plots`), ``run.json`` (with the runtime).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from dataclasses import asdict
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from agents.paths import results_dir, results_help  # noqa: E402

from mepam_env.control.predicted import PredictorParams  # noqa: E402

from . import report as R  # noqa: E402
from .optional import has_image_extraction  # noqa: E402
from .zwidth_protocol import (CONTROLLERS, DEFAULT_B, ENCODER_BOUNDARY_K, ENCODER_SOURCES,  # noqa: E402,F401
                              HANDS, PROTOCOL, QUICK_SOURCES, SLOW_SOURCES, SOURCES, VISION_ONLY_SOURCES, Protocol,
                              Rig, all_sources, available_controllers, b_label, curve, evaluate, k_grid, ramp_push)
from .zwidth_targets import target_summary  # noqa: E402

# ---- command line ----------------------------------------------------------------------

KMAX_HEADERS = ("device", "source", "controller", "hand", f"K_max at B = {DEFAULT_B:g} (N/m)",
                "K_max at B = K T/2 (N/m)",
                "evaluations")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=results_dir("zwidth"), help=results_help("zwidth"))
    parser.add_argument("--quick", action="store_true",
                        help=f"sources {', '.join(QUICK_SOURCES)}, default hand, B = {DEFAULT_B:g} and K T/2, "
                             "9 K points")
    parser.add_argument("--sources", nargs="+", default=None, metavar="SOURCE",
                        help="pose sources (default: all, incl. any other registered in POSE_SOURCES)")
    parser.add_argument("--controllers", nargs="+", default=None, metavar="CTRL",
                        help=f"controllers (default: those available of {', '.join(CONTROLLERS)})")
    parser.add_argument("--hands", nargs="+", default=None, choices=list(HANDS))
    parser.add_argument("--b-values", nargs="+", type=float, default=None,
                        help="virtual dampings (N s/m) of the curves (default 0 1 2 5 10 20; quick: 2)")
    parser.add_argument("--k-points", type=int, default=None, help="K grid points, 100..20,000 N/m (25; quick 9)")
    parser.add_argument("--device-errors", nargs="+", default=["none"], choices=("none", "typical"),
                        help="device settings (typical: the device of seed 0); every row runs on each")
    parser.add_argument("--no-kt2", action="store_true", help="skip the B = K T / 2 curve")
    parser.add_argument("--predictor-lead-s", type=float, default=None,
                        help="PredictorParams.lead_s (s) for the vision*_predicted rows (default: the source's, 0)")
    parser.add_argument("--skip-ramp-push", action="store_true",
                        help="skip the controllers benchmark's ramp push table")


def run(args: argparse.Namespace) -> int:
    from .zwidth_plots import plot_zwidth  # matplotlib only when plotting

    total = R.Stopwatch()
    out = R.ensure_dir(args.out)
    srcs = all_sources()
    sources = list(args.sources or (QUICK_SOURCES if args.quick else srcs))
    unknown = [s for s in sources if s not in srcs]
    if unknown:
        raise SystemExit(f"unknown sources {unknown}; valid: {list(srcs)}")
    notes = []
    if not has_image_extraction():
        for src in [s for s in sources if s in SLOW_SOURCES]:
            sources.remove(src)
            notes.append(f"{src} skipped: mepam_env.vision.extraction is missing")
    controllers = list(args.controllers or (["zero", "damping"] if args.quick else available_controllers()))
    for c in controllers:
        if c not in available_controllers():
            raise SystemExit(f"controller {c!r} is not available here; valid: {available_controllers()}")
    hands = list(args.hands or (["default"] if args.quick else HANDS))
    b_values = list(args.b_values if args.b_values is not None else ([DEFAULT_B] if args.quick
                                                                     else [0.0, 1.0, 2.0, 5.0, 10.0, 20.0]))
    if DEFAULT_B not in b_values:
        b_values.append(DEFAULT_B)
    grid = k_grid(args.k_points or (9 if args.quick else 25))
    print(R.cpu_summary())
    print(f"zwidth: {len(sources)} sources x {len(controllers)} controllers x {len(hands)} hands; B = "
          f"{', '.join(f'{b:g}' for b in b_values)} and K T/2; {len(grid)} K points {grid[0]:g}..{grid[-1]:g} N/m")
    points, kmax_rows, transp = [], [], []
    cells = [(dev, src) for dev in args.device_errors for src in sources]
    for dev, src in cells:
        slow = src in SLOW_SOURCES
        for ctrl in controllers:
            for hand in hands:
                cpu0 = time.process_time()
                with R.Stopwatch() as sw:
                    lead = args.predictor_lead_s
                    pred = (PredictorParams(lead_s=lead) if lead is not None
                            and str(srcs[src]["pose_source"]).endswith("_predicted") else None)
                    rig = Rig(srcs[src], ctrl, HANDS[hand], device_errors=dev, predictor=pred)
                    g = k_grid(9) if slow else grid
                    row = {"device": dev, "source": src, "controller": ctrl, "hand": hand, "evaluations": 0}
                    tied = [] if (slow or args.no_kt2) else ["KT/2"]
                    for b in ([DEFAULT_B] if slow else b_values) + tied:
                        k, pts = curve(rig, g, b)
                        row[f"kmax_{b_label(b)}"] = k
                        row["evaluations"] += len(pts)
                        points += [{"device": dev, "source": src, "controller": ctrl, "hand": hand,
                                    "curve": b_label(b), **p} for p in pts]
                    if CONTROLLERS[ctrl].get("passivity") or src == "encoder":
                        wide = CONTROLLERS[ctrl].get("passivity") and not slow
                        ks = sorted({*map(float, k_grid(5)), *ENCODER_BOUNDARY_K}) if wide else ENCODER_BOUNDARY_K
                        for k in ks:
                            p = evaluate(rig, float(k), DEFAULT_B)
                            transp.append({"device": dev, "source": src, "controller": ctrl, "hand": hand,
                                           "K": float(k), "force_rmse_n": p["force_rmse_n"],
                                           "created_mj": p["created_mj"], "passive": p["passive"]})
                    rig.close()
                row["cpu_s"] = time.process_time() - cpu0
                kmax_rows.append(row)
                print(f"  {dev} / {src} / {ctrl} / {hand}: K_max(B={DEFAULT_B:g}) = "
                      f"{row[f'kmax_{b_label(DEFAULT_B)}']:,.0f} N/m, K_max(K T/2) = "
                      f"{row.get('kmax_K T/2', math.nan):,.0f} N/m ({row['evaluations']} points, "
                      f"{row['cpu_s']:.1f} s CPU, {sw.elapsed_s:.1f} s wall)", flush=True)

    def fk(x) -> str:
        if x is None or not math.isfinite(x):
            return "-"
        return f"< {grid[0]:g}" if x == 0.0 else (f">= {x:,.0f}" if x >= grid[-1] else f"{x:,.0f}")

    md = R.markdown_table(KMAX_HEADERS, [[r["device"], r["source"], r["controller"], r["hand"],
                                          fk(r[f"kmax_{b_label(DEFAULT_B)}"]), fk(r.get("kmax_K T/2", math.nan)),
                                          r["evaluations"]] for r in kmax_rows])
    print("\n## Largest passive K (user-port energy created <= 2 % of F^2/2K, no oscillation)\n")
    print(md)
    curve_keys = [k for k in kmax_rows[0] if k.startswith("kmax_")] if kmax_rows else []
    R.write_text(out / "kmax.md", md)
    R.write_csv(out / "kmax.csv", ["device", "source", "controller", "hand", "evaluations", "cpu_s"] + curve_keys,
                [[r["device"], r["source"], r["controller"], r["hand"], r["evaluations"], r["cpu_s"]]
                 + [r.get(k, "") for k in curve_keys] for r in kmax_rows])
    pkeys = ["device", "source", "controller", "hand", "curve", "K", "B", "passive", "created_mj", "tol_mj",
             "created_tap_mj",
             "created_ramp_mj", "rule_gap_mj", "osc_rms_n", "force_rmse_n", "terminated"]
    R.write_csv(out / "zwidth.csv", pkeys, [[p.get(k, "") for k in pkeys] for p in points])
    if transp:
        tmd = R.markdown_table(("device", "source", "controller", "hand", "K (N/m)", "force RMSE (N)", "created (mJ)",
                                "passive"),
                               [[t["device"], t["source"], t["controller"], t["hand"], f"{t['K']:,.0f}",
                                 f"{t['force_rmse_n']:.3f}", f"{t['created_mj']:.4f}", "yes" if t["passive"] else "no"]
                                for t in transp])
        print(f"\n## Transparency at fixed K (ramp push, B = {DEFAULT_B:g} N s/m): passivity controllers and the "
              "encoder reference\n")
        print(tmd)
        R.write_text(out / "transparency.md", tmd)
    for line in target_summary(kmax_rows, grid[-1]):
        print(line)
    rp_rows = []
    for src in ([] if args.skip_ramp_push else sources):
        for ctrl in controllers:
            r = ramp_push(srcs[src], ctrl)
            rp_rows.append([src, ctrl, f"{r['created_mj']:.3f}", f"{r['end_mj']:+.3f}", f"{r['force_rmse_n']:.3f}",
                            "yes" if r["terminated"] else "no"])
    rp_h = ("source", "controller", "port energy created (mJ)", "port E end (mJ)", "force RMSE (N)", "terminated")
    rp_md = R.markdown_table(rp_h, rp_rows)
    if rp_rows:
        print("\n## Ramp push (controllers benchmark wall, K = 2,000 N/m, B = 2 N s/m; seed 5, 1.5 s): user port\n")
        print(rp_md)
        R.write_text(out / "ramp_push.md", rp_md)
        R.write_csv(out / "ramp_push.csv", rp_h, rp_rows)
    from mepam_env.kinematics.home import home_pose
    from mepam_env.sim import MEPaMSim

    from .zwidth_theory import physical_damping_ns_per_m

    sim = MEPaMSim()
    b_dev = physical_damping_ns_per_m(sim, home_pose(sim.params))
    sim.close()
    print(f"- theory (zero residual, exact pose): K_max = (b + B) / T with the model's b = {b_dev:.3f} N s/m "
          f"(docs/zwidth.md): {(b_dev + DEFAULT_B) / 1e-3:,.0f} N/m at B = {DEFAULT_B:g} N s/m")
    pngs = plot_zwidth(kmax_rows, b_values, out, b_dev)
    R.write_text(out / "run.json", json.dumps({
        "quick": bool(args.quick), "predictor_lead_s": args.predictor_lead_s, "sources": sources,
        "controllers": controllers, "hands": hands,
        "b_values": b_values, "k_grid": list(map(float, grid)), "protocol": asdict(PROTOCOL), "notes": notes,
        "runtime_s": total.elapsed_s, "cpu_time_s": time.process_time(), "cpu": R.cpu_info()}, indent=2, default=str))
    for n in notes:
        print(f"- {n}")
    print(f"- plots: {', '.join(str(p) for p in pngs)}")
    print(f"- wrote kmax.{{md,csv}}, zwidth.csv, run.json to {out}; total run time {total.elapsed_s:.1f} s wall, "
          f"{time.process_time():.1f} s CPU")
    return 0
