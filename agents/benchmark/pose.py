"""``pose`` mode: the paper's section IV simulation, reproduced, and the estimator's speed.

Trajectory (paper section IV): from ``X_d0 = [0, 0, 0.180, -pi/4, 0, 0]``,
``q0 = IK(X_d0)`` and actuator rates ``q_dot = k sin t`` with
``k`` = :data:`.trajectory.RATE_AMPLITUDES` (order q1a, q1b, q2a, q2b, q3a, q3b),
so ``q(t) = q0 + k (1 - cos t)``, 10 s at 1 kHz (10,001 samples; ``--quick``:
100 Hz). The true pose is ``forward_kinematics(q(t), near=previous true pose)``.

For each noise model the six edge lines are generated from the true pose and
the pose is estimated with ``near`` = the previous estimate (None after a
failure). Errors: ``|p_est - p_true|`` of B_1 (m) and the geodesic rotation angle
(rad). Statistics are over the successful estimates; failures are counted.
All randomness comes from one ``numpy.random.default_rng(seed)``.

Outputs (``--out``, default ``results/pose``): figures ``fig10..fig15_*.png`` and
``errors_all_noise_models.png``, ``accuracy.{md,csv}``, ``speed.{md,csv}``,
``pose_errors.npz`` (all curves) and ``summary.json``.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mepam_env.kinematics import forward_kinematics, inverse_kinematics, jacobian
from mepam_env.vision import estimate_pose_from_lines, estimate_poses_from_lines, leg_edge_lines

from ..paths import results_dir, results_help
from . import pose_plots as P
from . import report as R
from .trajectory import actuator_trajectory, tracked_poses

DURATION_S = 10.0
NOISE_MODELS: tuple[tuple[str, object], ...] = (
    ("none", "none"),
    ("paper", "paper"),
    ("gaussian 0.3 px", ("gaussian", 0.3)),
    ("gaussian 1.0 px", ("gaussian", 1.0)),
)
"""(label, noise spec for ``leg_edge_lines``)."""

PAPER_ORDERS = {"none": ("~1e-10", "~1e-7"), "paper": ("~1e-4", "~1e-2")}
"""Orders of magnitude reported by the paper (position m, orientation rad)."""

TARGET_SINGLE_US = 30.0
TARGET_BATCH_PER_S = 300_000.0


@dataclass
class Trajectory:
    """Sample times (N,), actuator angles (N, 6), true poses and their vectors (N, 6)."""

    t: np.ndarray
    q: np.ndarray
    poses: list
    vectors: np.ndarray


@dataclass
class Track:
    """One noise model run along the trajectory. Arrays are NaN where the estimate failed."""

    label: str
    noise: object
    lines: np.ndarray  # (N, 3, 2, 3)
    est_vectors: np.ndarray  # (N, 6)
    est_positions: np.ndarray  # (N, 3)
    pos_err: np.ndarray  # (N,)
    ori_err: np.ndarray  # (N,)
    ok: np.ndarray  # (N,) bool
    reasons: Counter = field(default_factory=Counter)

    @property
    def failures(self) -> int:
        return int((~self.ok).sum())


# ---- simulation ----------------------------------------------------------------


def make_trajectory(rate_hz: float, duration_s: float = DURATION_S, params=None) -> Trajectory:
    """The paper's actuator trajectory and its true poses (FK tracked from X_d0)."""
    n = int(round(duration_s * rate_hz)) + 1
    t = np.linspace(0.0, duration_s, n)
    q = actuator_trajectory(t, 1.0, params)
    poses = tracked_poses(q, params, desc="true poses (FK)")
    return Trajectory(t, q, poses, np.array([p.to_vector() for p in poses]))


def track_noise_model(traj: Trajectory, label: str, noise, rng: np.random.Generator) -> Track:
    """Generate the lines for every true pose and track the pose estimate along the trajectory."""
    n = len(traj.t)
    lines = np.zeros((n, 3, 2, 3))
    est_vec = np.full((n, 6), np.nan)
    est_pos = np.full((n, 3), np.nan)
    pos_err = np.full(n, np.nan)
    ori_err = np.full(n, np.nan)
    ok = np.zeros(n, dtype=bool)
    reasons: Counter = Counter()
    prev = None
    for k in R.progress(range(n), desc=f"estimate [{label}]"):
        true = traj.poses[k]
        lines[k] = leg_edge_lines(true, noise=noise, rng=rng)
        est = estimate_pose_from_lines(lines[k], near=prev)
        prev = est.pose if est.ok else None
        if not est.ok:
            reasons[est.reason] += 1
            continue
        ok[k] = True
        est_vec[k] = est.pose.to_vector()
        est_pos[k] = est.pose.position
        pos_err[k], ori_err[k] = est.pose.error_to(true)
    return Track(label, noise, lines, est_vec, est_pos, pos_err, ori_err, ok, reasons)


# ---- accuracy table ------------------------------------------------------------


def error_stats(err: np.ndarray) -> tuple[float | None, float | None, float | None]:
    """(median, 90th percentile, max) of the finite entries; Nones when there are none."""
    e = err[np.isfinite(err)]
    if e.size == 0:
        return None, None, None
    return float(np.median(e)), float(np.percentile(e, 90)), float(e.max())


ACCURACY_HEADERS = (
    "noise", "samples", "failures",
    "pos median (m)", "pos p90 (m)", "pos max (m)",
    "ori median (rad)", "ori p90 (rad)", "ori max (rad)",
    "paper pos (m)", "paper ori (rad)",
)


def accuracy_rows(tracks: list[Track]) -> tuple[list[list], list[list]]:
    """Rows for the Markdown table (formatted) and for the CSV (raw numbers, '' when missing)."""
    md, csv_rows = [], []
    for tr in tracks:
        ps, os_ = error_stats(tr.pos_err), error_stats(tr.ori_err)
        paper = PAPER_ORDERS.get(tr.label, ("-", "-"))
        md.append([tr.label, len(tr.ok), tr.failures, *map(R.fmt_sci, ps), *map(R.fmt_sci, os_), *paper])
        csv_rows.append([tr.label, len(tr.ok), tr.failures,
                         *("" if v is None else v for v in ps + os_), *paper])
    return md, csv_rows


# ---- speed ---------------------------------------------------------------------


def batch_consistency(tracks: list[Track]) -> dict:
    """Batched (working mode) vs tracked single-sample estimates on the same lines."""
    out = {}
    for tr in tracks:
        b = estimate_poses_from_lines(tr.lines)
        both = b.ok & tr.ok
        dp = np.abs(b.positions[both] - tr.est_positions[both]).max() if both.any() else 0.0
        out[tr.label] = {"ok_flag_mismatches": int((b.ok != tr.ok).sum()), "max_abs_dp_m": float(dp)}
    return out


def speed_benchmark(traj: Trajectory, tracks: list[Track], batch_n: int, quick: bool) -> list[dict]:
    """Per-call times of the estimator and the kinematics, and the batched estimator's rate."""
    nb = 10 if quick else 30
    mid = len(traj.t) // 2
    pose, q = traj.poses[mid], traj.q[mid]
    lines = leg_edge_lines(pose, noise="paper")
    timing_rng = np.random.default_rng(0)  # timing only: leaves the run's generator alone
    pool = np.concatenate([tr.lines for tr in tracks])  # every trajectory line, all noise models
    big = np.ascontiguousarray(np.resize(pool, (batch_n,) + pool.shape[1:]))

    def single(name, fn, *a, target=None, **kw):
        us = R.median_call_time_us(fn, *a, n_batches=nb, warmup_calls=50, **kw)
        return {"call": name, "us_per_call": us, "per_s": 1e6 / us,
                "target": f"<= {target:g} us" if target else "",
                "meets": ("yes" if us <= target else "NO") if target else ""}

    def batched():
        estimate_poses_from_lines(big[:100])  # warm-up (JIT)
        rate = R.best_rate_per_s(lambda: estimate_poses_from_lines(big), batch_n, repeats=3)
        return {"call": f"estimate_poses_from_lines(N={batch_n:,})", "us_per_call": 1e6 / rate,
                "per_s": rate, "target": f">= {TARGET_BATCH_PER_S:,.0f} /s",
                "meets": "yes" if rate >= TARGET_BATCH_PER_S else "NO"}

    jobs = [
        lambda: single("estimate_pose_from_lines(lines, near=prev)", estimate_pose_from_lines, lines,
                       near=pose, target=TARGET_SINGLE_US),
        lambda: single("estimate_pose_from_lines(lines)  [working mode]", estimate_pose_from_lines, lines,
                       target=TARGET_SINGLE_US),
        batched,
        lambda: single("inverse_kinematics(pose)", inverse_kinematics, pose),
        lambda: single("forward_kinematics(q, near=pose)", forward_kinematics, q, near=pose),
        lambda: single("jacobian(q, pose)", jacobian, q, pose),
        lambda: single('leg_edge_lines(pose, noise="paper")', leg_edge_lines, pose, noise="paper"),
        lambda: single('leg_edge_lines(pose, noise=("gaussian", 1.0))', leg_edge_lines, pose,
                       noise=("gaussian", 1.0), rng=timing_rng),
    ]
    return [job() for job in R.progress(jobs, desc="speed")]


SPEED_HEADERS = ("call", "time per call (us)", "calls/s", "target", "meets")


def speed_table_rows(rows: list[dict]) -> list[list]:
    return [[r["call"], f"{r['us_per_call']:.2f}", f"{r['per_s']:,.0f}", r["target"], r["meets"]] for r in rows]


# ---- outputs -------------------------------------------------------------------


def make_figures(traj: Trajectory, tracks: list[Track], out: Path) -> list[Path]:
    """Figs 10-12 (no noise), 13-15 (paper noise) and the all-models overview."""
    by_label = {tr.label: tr for tr in tracks}
    files = []
    for first_fig, label, what in ((10, "none", "without noise"), (13, "paper", "with the paper's 1-pixel noise")):
        tr = by_label[label]
        fail = f" ({tr.failures} failures)" if tr.failures else ""
        files.append(P.plot_pose_vector(
            traj.t, traj.vectors, tr.est_vectors,
            f"Fig. {first_fig} analogue: estimated (solid) and true (dashed) pose, {what}{fail}",
            out / f"fig{first_fig}_pose_vector_{label}.png"))
        files.append(P.plot_error(
            traj.t, tr.pos_err, r"$\|p_{est} - p_{true}\|$ (m)",
            f"Fig. {first_fig + 1} analogue: position error norm, {what}{fail}",
            out / f"fig{first_fig + 1}_position_error_{label}.png"))
        files.append(P.plot_error(
            traj.t, tr.ori_err, "orientation error (rad)",
            f"Fig. {first_fig + 2} analogue: orientation error (geodesic angle), {what}{fail}",
            out / f"fig{first_fig + 2}_orientation_error_{label}.png"))
    files.append(P.plot_overview(traj.t, [(tr.label, tr.pos_err, tr.ori_err) for tr in tracks],
                                 out / "errors_all_noise_models.png"))
    return files


def save_arrays(traj: Trajectory, tracks: list[Track], path: Path) -> Path:
    """All curves in one ``.npz`` (keys ``t``, ``q``, ``true``, and ``<key>_est/_pos_err/_ori_err/_ok``)."""
    data = {"t": traj.t, "q": traj.q, "true": traj.vectors}
    for tr in tracks:
        key = tr.label.replace(" ", "_").replace(".", "p")
        data.update({f"{key}_est": tr.est_vectors, f"{key}_pos_err": tr.pos_err,
                     f"{key}_ori_err": tr.ori_err, f"{key}_ok": tr.ok})
    np.savez_compressed(path, **data)
    return path


# ---- CLI -----------------------------------------------------------------------


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=results_dir("pose"), help=results_help("pose"))
    parser.add_argument("--quick", action="store_true", help="100 Hz trajectory and fewer timing batches")
    parser.add_argument("--seed", type=int, default=0, help="seed of the one numpy Generator")
    parser.add_argument("--batch-n", type=int, default=100_000, help="lines in the batched-estimator benchmark")


def run(args: argparse.Namespace) -> int:
    if args.batch_n < 1:
        raise SystemExit("--batch-n must be >= 1")
    total = R.Stopwatch()
    out = R.ensure_dir(args.out)
    rate_hz = 100.0 if args.quick else 1000.0
    rng = np.random.default_rng(args.seed)
    print(R.cpu_summary())
    print(f"trajectory: {DURATION_S:g} s at {rate_hz:g} Hz, seed {args.seed}, output {out}")

    phases = {}
    with R.Stopwatch() as sw:
        traj = make_trajectory(rate_hz)
    phases["trajectory_s"] = sw.elapsed_s
    tracks = []
    for label, noise in NOISE_MODELS:
        with R.Stopwatch() as sw:
            tracks.append(track_noise_model(traj, label, noise, rng))
        phases[f"track_{label}_s"] = sw.elapsed_s

    md_rows, csv_rows = accuracy_rows(tracks)
    acc_md = R.markdown_table(ACCURACY_HEADERS, md_rows)
    R.write_text(out / "accuracy.md", acc_md)
    R.write_csv(out / "accuracy.csv", ACCURACY_HEADERS, csv_rows)
    print(f"\n## Accuracy ({len(traj.t):,} samples per noise model; stats over successful estimates)\n")
    print(acc_md)
    for tr in tracks:
        if tr.failures:
            print(f"  {tr.label}: {tr.failures} failures: {dict(tr.reasons)}")

    with R.Stopwatch() as sw:
        figures = make_figures(traj, tracks, out)
        save_arrays(traj, tracks, out / "pose_errors.npz")
    phases["figures_s"] = sw.elapsed_s

    with R.Stopwatch() as sw:
        consistency = batch_consistency(tracks)  # also compiles the batched kernel
    phases["batch_check_s"] = sw.elapsed_s
    with R.Stopwatch() as sw:
        speed = speed_benchmark(traj, tracks, args.batch_n, args.quick)
    phases["speed_s"] = sw.elapsed_s
    speed_md = R.markdown_table(SPEED_HEADERS, speed_table_rows(speed), align="lrrll")
    R.write_text(out / "speed.md", R.cpu_summary() + "\n\n" + speed_md)
    R.write_csv(out / "speed.csv", ("call", "us_per_call", "per_s", "target", "meets"),
                [[r["call"], r["us_per_call"], r["per_s"], r["target"], r["meets"]] for r in speed])
    print(f"\n## Speed ({R.cpu_summary()})\n")
    print(speed_md)
    worst = max(v["max_abs_dp_m"] for v in consistency.values())
    flags = sum(v["ok_flag_mismatches"] for v in consistency.values())
    print(f"\nbatched vs tracked single-sample estimates: max |dp| = {worst:.2e} m, ok-flag mismatches = {flags}")

    summary = {
        "cpu": R.cpu_info(), "seed": args.seed, "quick": bool(args.quick), "rate_hz": rate_hz,
        "samples": len(traj.t), "accuracy": [dict(zip(ACCURACY_HEADERS, r)) for r in csv_rows],
        "failure_reasons": {tr.label: dict(tr.reasons) for tr in tracks},
        "speed": speed, "batch_consistency": consistency, "phases_s": phases,
        "runtime_s": total.elapsed_s, "figures": [f.name for f in figures],
    }
    R.write_text(out / "summary.json", json.dumps(summary, indent=2, default=float))

    fails = sum(tr.failures for tr in tracks)
    missed = [r["call"] for r in speed if r["meets"] == "NO"]
    print("\n## Summary")
    print(f"- samples per noise model: {len(traj.t):,}; failed estimates: {fails} "
          f"({', '.join(f'{tr.label}: {tr.failures}' for tr in tracks)})")
    print(f"- speed targets: {'all met' if not missed else 'MISSED: ' + '; '.join(missed)}")
    print(f"- phases: " + ", ".join(f"{k[:-2]} {v:.1f} s" for k, v in phases.items()))
    print(f"- wrote {len(figures)} figures, accuracy/speed .md/.csv, pose_errors.npz, summary.json to {out}")
    print(f"- total run time: {total.elapsed_s:.1f} s")
    return 0
