"""``wall`` mode: how well the haptic loop renders a stiff wall.

(a) Static accuracy per pose source. A floor (:class:`PlaneWall`, normal +z) at
``K = 2,000 N/m`` with ``b = PASSIVITY_MARGIN * K T / 2`` sits ``--gap-a-mm`` below the
start centroid (no reset noise); the user pushes down quasi-statically
(``push_into_wall``: 0 -> 3 N over ``ramp_s``, then held). Once settled (mean over the
last 0.5 s) the felt normal force (grip sensor) is compared with the ideal one (the
wall evaluated at the true pose); criterion: the means within 2 %; a second column flags a
felt force that has not settled (std over the window > 2 % of the ideal). Sources: oracle, then
vision with 'paper' noise and ('gaussian', 0.3 px), and encoder, plus two diagnostics
(noise-free vision with its default 250 Hz / 4 ms camera, and the same with no latency) that
separate the camera delay from the noise; the table gives each one's error and its extra
error against oracle.

(b) Dynamics of a ``K = 5,000 N/m`` wall at 1 kHz (oracle pose). ``b`` is chosen by
the passivity rule ``b > K T / 2`` (default margin 2) and compared with ``b = K T / 2``
and ``b = 0``. The user pushes fast (0 -> 3 N in 50 ms) so the contact rings.
Reported: penetration overshoot, settling time (2 % band on the penetration, from
contact onset), steady-state felt-vs-ideal error, and the energy balance G(t) of
:mod:`.traces` (work of the commanded wrench on the true motion plus the wall's
stored energy; ideal wall: G <= 0). ``max G`` is the largest transient excess (a ZOH
wall stores, unopposed, the energy of its first contact period, a few uJ); the
verdict "passive" is ``G(end) <= 0``: over the episode, the sampled wall dissipated
at least what it created. Both parts also report the energy created at the user port,
``max(0, -min_t E(t))`` of ``info["energy_user_port_j"]`` (DESIGN.md 8: the grip wrench on
the true handle motion), ``port created``.
Plot: penetration and felt vs ideal force over time, ``wall_5000.png`` (:mod:`.wall_plots`).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from agents.baselines import ZeroResidual
from agents.metrics import run_episode
from agents.paths import results_dir, results_help
from mepam_env.env import MEPaMHapticEnv
from mepam_env.haptics import (DEFAULT_CONTROL_DT_S, HOME_CENTROID_M, PASSIVITY_MARGIN, PlaneWall, make_profile,
                              passivity_min_damping)

from . import report as R
from .traces import PoseRecorder, energy_balance, energy_created_j, step_response, user_port_created_j, window_mean
from .wall_plots import plot_dynamic

SETTLE_WINDOW_S = 0.5
STATIC_TOLERANCE = 0.02
SOURCES_A = (
    ("oracle", {"pose_source": "oracle"}),
    ("vision paper", {"pose_source": "vision", "noise": "paper"}),
    ("vision gaussian 0.3 px", {"pose_source": "vision", "noise": ("gaussian", 0.3)}),
    ("encoder", {"pose_source": "encoder"}),
    ("vision none (latency only)", {"pose_source": "vision", "noise": "none"}),
    ("vision none, 0 latency", {"pose_source": "vision", "noise": "none", "camera_latency_s": 0.0}),
)
"""(label, env kwargs) of part (a); the first is the reference. The last two are diagnostics: the
noise-free camera (250 Hz, 4 ms latency by default) and the same without latency."""


def start_centroid():
    """Centroid at reset with no reset noise (the home pose)."""
    return np.array(HOME_CENTROID_M, float)


def wall_episode(stiffness: float, damping: float, gap_m: float, env_kw: dict, profile_kw: dict,
                 episode_s: float, seed: int, device_errors="none") -> dict:
    """One episode against a floor ``gap_m`` below the start centroid with the zero residual
    (``device_errors``: the env argument, e.g. ``"typical"``: a device drawn from ``seed``)."""
    c = start_centroid()
    wall = PlaneWall(point_m=(c[0], c[1], c[2] - gap_m), normal=(0.0, 0.0, 1.0), stiffness_n_per_m=stiffness,
                     damping_ns_per_m=damping)
    env = MEPaMHapticEnv(task=wall, profile=make_profile("push_into_wall", **profile_kw),
                         reset_noise_m=0.0, reset_noise_rad=0.0, episode_length_s=episode_s,
                         **{"device_errors": device_errors, **env_kw})
    rec = PoseRecorder()
    res = run_episode(env, ZeroResidual(env.action_space), seed=seed, frame_fn=rec)
    env.close()
    n = np.asarray(wall.normal)
    g = energy_balance(rec.centroids, rec.rotations, rec.commanded_wrench(), wall)
    return {"t": res.times_s, "felt_n": res.wrench_felt[:, :3] @ n, "ideal_n": res.wrench_ideal[:, :3] @ n,
            "penetration_m": rec.penetration_m(), "energy_j": g, "port_j": rec.energy_user_port_j, "result": res}


# ---- (a) ------------------------------------------------------------------------------

def static_accuracy(quick: bool, seeds: int, gap_m: float, device_errors="none") -> list[dict]:
    k = 2000.0
    b = PASSIVITY_MARGIN * passivity_min_damping(k, DEFAULT_CONTROL_DT_S)
    ramp, length = (0.5, 1.5) if quick else (1.0, 3.0)
    rows = []
    for label, env_kw in R.progress(SOURCES_A, "wall (a)"):
        per = []
        noisy = isinstance(env_kw.get("noise"), tuple)  # 'paper' (pixel rounding) and 'none' are deterministic
        for s in range(seeds if noisy else 1):
            ep = wall_episode(k, b, gap_m, env_kw, {"peak_force_n": 3.0, "ramp_s": ramp}, length, seed=s,
                              device_errors=device_errors)
            felt = window_mean(ep["t"], ep["felt_n"], SETTLE_WINDOW_S)
            ideal = window_mean(ep["t"], ep["ideal_n"], SETTLE_WINDOW_S)
            w = ep["t"] >= ep["t"][-1] - SETTLE_WINDOW_S + 1e-12
            per.append({"felt": felt, "ideal": ideal, "err_pct": 100.0 * abs(felt - ideal) / abs(ideal),
                        "port_created_mj": user_port_created_j(ep["port_j"]) * 1e3,
                        "felt_std": float(ep["felt_n"][w].std()),
                        "est_mm": float(ep["result"].estimation_error_m[w].mean() * 1e3),
                        "terminated": ep["result"].terminated})
        rows.append({"source": label, "K": k, "b": b, "seeds": len(per), "pose_source": env_kw["pose_source"],
                     **{key: float(np.mean([p[key] for p in per])) for key in ("felt", "ideal", "err_pct",
                                                                              "felt_std", "est_mm",
                                                                              "port_created_mj")},
                     "err_pct_max": float(max(p["err_pct"] for p in per)),
                     "terminated": sum(p["terminated"] for p in per)})
    ref = rows[0]["err_pct"]
    for r in rows:
        r["extra_pct"] = r["err_pct"] - ref
        r["within_2pct"] = r["err_pct_max"] <= 100.0 * STATIC_TOLERANCE
        r["steady"] = r["felt_std"] <= STATIC_TOLERANCE * abs(r["ideal"])
    return rows


A_HEADERS = ("source", "seeds", "felt F_n (N)", "ideal F_n (N)", "|error| (%)", "max over seeds (%)",
             "extra vs oracle (pp)", "felt std (N)", "est. error (mm)", "mean within 2 %", "steady (std < 2 %)",
             "port created (mJ)")


def a_table(rows: list[dict]) -> str:
    return R.markdown_table(A_HEADERS, [[r["source"], r["seeds"], f"{r['felt']:.4f}", f"{r['ideal']:.4f}",
                                         f"{r['err_pct']:.3f}", f"{r['err_pct_max']:.3f}", f"{r['extra_pct']:+.3f}",
                                         f"{r['felt_std']:.4f}", f"{r['est_mm']:.4f}",
                                         "yes" if r["within_2pct"] else "NO",
                                         "yes" if r["steady"] else "NO (limit cycle)",
                                         f"{r['port_created_mj']:.4f}"] for r in rows])


# ---- (b) ------------------------------------------------------------------------------

def dynamic_response(quick: bool, gap_m: float, device_errors="none") -> tuple[list[dict], dict]:
    k, dt = 5000.0, DEFAULT_CONTROL_DT_S
    kt2 = passivity_min_damping(k, dt)
    length = 1.5 if quick else 3.5
    cases = (("b = %g K T/2" % PASSIVITY_MARGIN, PASSIVITY_MARGIN * kt2), ("b = K T/2", kt2), ("b = 0", 0.0))
    rows, traces = [], {}
    for label, b in R.progress(cases, "wall (b)"):
        ep = wall_episode(k, b, gap_m, {"pose_source": "oracle"}, {"peak_force_n": 3.0, "ramp_s": 0.05}, length,
                          seed=0, device_errors=device_errors)
        sr = step_response(ep["t"], ep["penetration_m"], SETTLE_WINDOW_S, band=0.02)
        felt = window_mean(ep["t"], ep["felt_n"], SETTLE_WINDOW_S)
        ideal = window_mean(ep["t"], ep["ideal_n"], SETTLE_WINDOW_S)
        e = ep["energy_j"]
        rows.append({"case": label, "K": k, "b": b, "KT/2": kt2, "onset_s": sr["onset_s"],
                     "penetration_mm": sr["final"] * 1e3, "overshoot_pct": sr["overshoot_pct"],
                     "settling_s": sr["settling_time_s"], "ss_error_pct": 100.0 * (felt - ideal) / ideal,
                     "felt": felt, "ideal": ideal, "energy_created_mj": energy_created_j(e) * 1e3,
                     "port_created_mj": user_port_created_j(ep["port_j"]) * 1e3,
                     "port_end_mj": float(ep["port_j"][-1]) * 1e3,
                     "energy_max_at_s": float(np.argmax(e)) * dt, "energy_final_mj": float(e[-1]) * 1e3,
                     "terminated": ep["result"].terminated, "passive": float(e[-1]) <= 0.0})
        traces[label] = ep
    return rows, traces


B_HEADERS = ("case", "b (N s/m)", "K T/2 (N s/m)", "contact at (s)", "penetration (mm)", "overshoot (%)",
             "settling 2 % (s)", "ss error felt vs ideal (%)", "max G (mJ)", "at (s)", "G(end) (mJ)",
             "passive (G(end) <= 0)", "port created (mJ)", "port E end (mJ)")


def b_table(rows: list[dict]) -> str:
    def f(x, d):
        return "not settled" if x != x else f"{x:.{d}f}"

    return R.markdown_table(B_HEADERS, [[r["case"], f"{r['b']:.2f}", f"{r['KT/2']:.2f}", f"{r['onset_s']:.3f}",
                                         f"{r['penetration_mm']:.4f}", f"{r['overshoot_pct']:.1f}",
                                         f(r["settling_s"], 3), f"{r['ss_error_pct']:+.4f}",
                                         f"{r['energy_created_mj']:.4f}", f"{r['energy_max_at_s']:.3f}",
                                         f"{r['energy_final_mj']:+.4f}",
                                         "yes" if r["passive"] else "NO", f"{r['port_created_mj']:.4f}",
                                         f"{r['port_end_mj']:+.4f}"] for r in rows])


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=results_dir("wall"), help=results_help("wall"))
    parser.add_argument("--quick", action="store_true", help="shorter episodes, one seed per noisy source")
    parser.add_argument("--seeds", type=int, default=None,
                        help="seeds per random (gaussian) source in (a) (default 3; quick 1)")
    parser.add_argument("--gap-a-mm", type=float, default=1.0, help="(a): wall this far below the start centroid")
    parser.add_argument("--gap-b-mm", type=float, default=0.5, help="(b): wall this far below the start centroid")
    parser.add_argument("--device-errors", default="none", choices=("none", "typical", "worn"),
                        help="simulated device errors (env device_errors; a device per seed)")


def run(args: argparse.Namespace) -> int:
    total = R.Stopwatch()
    out = R.ensure_dir(args.out)
    seeds = args.seeds or (1 if args.quick else 3)
    print(R.cpu_summary())
    device_errors = getattr(args, "device_errors", "none")
    rows_a = static_accuracy(args.quick, seeds, args.gap_a_mm * 1e-3, device_errors)
    ta = a_table(rows_a)
    print(f"\n## (a) Static wall accuracy: K = 2,000 N/m, b = {rows_a[0]['b']:.2f} N s/m, quasi-static push to 3 N"
          f" (mean over the last {SETTLE_WINDOW_S} s)\n")
    print(ta)
    rows_b, traces = dynamic_response(args.quick, args.gap_b_mm * 1e-3, device_errors)
    tb = b_table(rows_b)
    print(f"\n## (b) 5,000 N/m wall at 1 kHz: passivity damping b > K T/2 = {rows_b[0]['KT/2']:.2f} N s/m\n")
    print(tb)
    png = plot_dynamic(traces, out / "wall_5000.png")
    R.write_text(out / "wall.md", "## (a)\n\n" + ta + "\n\n## (b)\n\n" + tb)
    R.write_csv(out / "wall_static.csv", list(rows_a[0]), [list(r.values()) for r in rows_a])
    R.write_csv(out / "wall_dynamic.csv", list(rows_b[0]), [list(r.values()) for r in rows_b])
    R.write_text(out / "summary.json", json.dumps({"static": rows_a, "dynamic": rows_b, "quick": bool(args.quick),
                                                   "runtime_s": total.elapsed_s}, indent=2, default=float))
    bad_a = [r["source"] for r in rows_a if not r["within_2pct"]]
    cycling = [r["source"] for r in rows_a if not r["steady"]]
    ref, zero = rows_b[0], rows_b[-1]
    print("\n## Summary")
    print(f"- (a) settled mean within 2 %: {'all sources' if not bad_a else 'NOT for ' + ', '.join(bad_a)}; "
          f"felt force oscillating (std > 2 % of the ideal): {', '.join(cycling) or 'none'}")
    print(f"- (b) {ref['case']}: overshoot {ref['overshoot_pct']:.1f} %, settling {ref['settling_s']:.3f} s, "
          f"G(end) {ref['energy_final_mj']:+.4f} mJ; b = 0: overshoot {zero['overshoot_pct']:.1f} %, "
          f"settling {zero['settling_s']:.3f} s, G(end) {zero['energy_final_mj']:+.4f} mJ "
          f"({'passive' if zero['passive'] else 'energy created: not passive'})")
    print(f"- plot: {png}")
    print(f"- wrote wall.md, wall_static.csv, wall_dynamic.csv, summary.json to {out}; "
          f"total run time {total.elapsed_s:.1f} s")
    return 0
