"""``estimator`` mode: the refined estimator vs the closed form vs the Cramér-Rao bound,
observability maps for a few camera placements, and the pose filter's error and latency.

1. Accuracy: for each sigma in :data:`SIGMAS_PX`, ``--n-poses`` random workspace poses
   (``sample_workspace_poses``), ``--draws`` draws of the gaussian edge-point model each. The
   closed form sees the TLS lines of those points; "refined (lines)" is
   ``estimate_pose_from_lines(..., method="refined")`` on the same lines; "refined (points)"
   is ``refine_pose`` on the points themselves (the ML problem). RMSE of ``|p - p_true|``
   (B_1, m) and of the geodesic angle (rad) are compared with ``sqrt(mean trace)`` of the
   CRLB's position / orientation blocks at the true poses. NEES: mean of
   ``e^T C^{-1} e`` with the refined estimate's own covariance C (6 if consistent).
2. Observability: CRLB std (sigma = 1 px) over a centroid grid at three heights, home
   orientation, for each camera of :data:`CAMERAS`.
3. Filter: the paper's actuator trajectory ``q0 + k (1 - cos(w t))`` at w = 1 rad/s (paper)
   and w = 2 pi rad/s (1 Hz, haptic speed), truth at 1 kHz, camera frames at
   ``--camera-hz`` (refined-points estimates, sigma ``--filter-sigma``, with their
   covariance). The controller's view at 1 kHz is compared: the last frame held vs the
   :class:`PoseFilter` (predicting between frames). Lag = peak of the cross-correlation
   of estimate and truth (mean removed, 1 ms lags, parabolic interpolation). The first
   second (filter start-up) is left out of the statistics.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from mepam_env.kinematics import sample_workspace_poses
from mepam_env.vision import PinholeCamera, estimate_pose_from_lines
from mepam_env.control.pose_filter import PoseFilter
from mepam_env.vision.so3 import exp_rotation, log_rotation
from mepam_env.vision.refine import EdgeObservations, gaussian_edge_points, refine_pose
from mepam_env.vision.uncertainty import crlb, observability_map

from ..paths import results_dir, results_help
from . import estimator_filter as F
from . import estimator_plots as EP
from . import report as R

SIGMAS_PX = (0.1, 0.3, 1.0)
_DEFAULT_FILTER = PoseFilter()
FILTER_SETTINGS = (("light", 1e-2, 50.0), ("default", _DEFAULT_FILTER.accel_psd, _DEFAULT_FILTER.angular_accel_psd),
                   ("heavy", 1e-6, 5e-3))
"""(label, accel_psd m^2/s^3, angular_accel_psd rad^2/s^3); "default" is PoseFilter's default."""


def cameras():
    cam = PinholeCamera()
    return (
        ("default", cam),
        ("shifted +5 cm x0, tilted 15 deg back", cam.with_pose([0.05, 0.0, 0.0], exp_rotation([0.0, -0.26, 0.0]))),
        ("10 cm lower", cam.with_pose([0.0, 0.0, -0.10], np.eye(3))),
        ("5 cm higher", cam.with_pose([0.0, 0.0, 0.05], np.eye(3))),
    )


def _theta_err(est, true) -> np.ndarray:
    """6-vector error ``[p_est - p_true, log(R_est R_true^T)]`` (m, rad): the tangent-space error of the NEES."""
    return np.concatenate([est.position - true.position, log_rotation(est.rotation @ true.rotation.T)])


# ---- 1. accuracy -----------------------------------------------------------------


def accuracy_study(poses, rng, draws: int = 1) -> tuple[list[dict], dict]:
    """Per sigma: RMSEs of the three estimators over ``draws`` noise draws per pose, the CRLB,
    and the refined-points / CRLB ratios with their standard errors (delta method)."""
    bounds = np.array([crlb(p, sigma_px=1.0) for p in R.progress(poses, desc="CRLB")])
    tr_pos, tr_ori = np.trace(bounds[:, :3, :3], axis1=1, axis2=2), np.trace(bounds[:, 3:, 3:], axis1=1, axis2=2)
    names = ("closed form", "refined (lines)", "refined (points)")
    rows, iters = [], []
    for sigma in SIGMAS_PX:
        err = {k: [] for k in names}
        nees, fails = [], 0
        for pose in R.progress([p for p in poses for _ in range(draws)], desc=f"accuracy sigma={sigma:g}"):
            ep = gaussian_edge_points(pose, sigma_px=sigma, rng=rng)
            cf = estimate_pose_from_lines(ep.lines)
            if not cf.ok:
                fails += 1
                continue
            rl = estimate_pose_from_lines(ep.lines, method="refined")
            rp = refine_pose(cf.pose, ep, sigma_px=sigma)
            for k, est in zip(names, (cf.pose, rl.pose, rp.pose)):
                err[k].append(est.error_to(pose))
            e = _theta_err(rp.pose, pose)
            nees.append(float(e @ np.linalg.solve(rp.covariance, e)))
            iters.append(rp.iterations)
        row = {"sigma_px": sigma, "samples": len(poses) * draws, "failures": fails,
               "crlb_pos_m": sigma * math.sqrt(tr_pos.mean()), "crlb_ori_rad": sigma * math.sqrt(tr_ori.mean()),
               "nees_mean": float(np.mean(nees)) if nees else math.nan}
        for k in names:
            sq = np.array(err[k]).reshape(-1, 2) ** 2
            for j, what in enumerate(("pos", "ori")):
                row[f"{k} {what}_rmse"] = math.sqrt(sq[:, j].mean()) if len(sq) else math.nan
                if k == names[2] and len(sq) > 1:
                    ratio = row[f"{k} {what}_rmse"] / row[f"crlb_{what}_{'m' if what == 'pos' else 'rad'}"]
                    se = ratio * sq[:, j].std(ddof=1) / math.sqrt(len(sq)) / (2.0 * sq[:, j].mean())
                    row[f"{what}_ratio"], row[f"{what}_ratio_se"] = ratio, se
        rows.append(row)
    return rows, {"mean_iterations": float(np.mean(iters)), "max_iterations": int(np.max(iters))}


def accuracy_table(rows: list[dict]) -> tuple[list[str], list[list]]:
    names = ("closed form", "refined (lines)", "refined (points)")
    headers = ["sigma (px)", "samples", "fail", "closed-form pos", "refined lines pos", "refined points pos",
               "CRLB pos", "ratio +- se", "closed-form ori", "refined lines ori", "refined points ori", "CRLB ori",
               "ratio +- se", "NEES (6)"]
    out = []
    for r in rows:
        cells = [f"{r['sigma_px']:g}", r["samples"], r["failures"]]
        for what, unit in (("pos", "m"), ("ori", "rad")):
            cells += [R.fmt_sci(r[f"{k} {what}_rmse"]) for k in names]
            cells += [R.fmt_sci(r[f"crlb_{what}_{unit}"]), f"{r[f'{what}_ratio']:.3f} +- {r[f'{what}_ratio_se']:.3f}"]
        out.append(cells + [f"{r['nees_mean']:.2f}"])
    return headers, out


# ---- 2. speed --------------------------------------------------------------------


def speed_study(pose, quick: bool) -> list[list]:
    nb = 10 if quick else 30
    ep = gaussian_edge_points(pose, sigma_px=1.0, rng=np.random.default_rng(0))  # timing only
    cf = estimate_pose_from_lines(ep.lines)
    obs = EdgeObservations.from_points(ep)
    flt = PoseFilter()
    flt.reset(pose)
    jobs = [
        ('estimate_pose_from_lines(lines)  [closed form]', lambda: estimate_pose_from_lines(ep.lines)),
        ('estimate_pose_from_lines(lines, method="refined")',
         lambda: estimate_pose_from_lines(ep.lines, method="refined")),
        (f"refine_pose(cf, EdgeObservations of {obs.n_residuals:,} points)",
         lambda: refine_pose(cf.pose, obs, sigma_px=1.0)),
        ("EdgeObservations.from_points(edge points)", lambda: EdgeObservations.from_points(ep)),
        ("refine_pose(cf, EdgePoints)  [compress + refine]", lambda: refine_pose(cf.pose, ep, sigma_px=1.0)),
        ("crlb(pose)", lambda: crlb(pose)),
        ("PoseFilter.predict(1 ms)", lambda: flt.predict(1e-3)),
        ("PoseFilter.step(pose, 1 ms, cov)", lambda: flt.step(pose, 1e-3, np.eye(6) * 1e-9)),
    ]
    rows = []
    for name, fn in R.progress(jobs, desc="speed"):
        us = R.median_call_time_us(fn, n_batches=nb, warmup_calls=20)
        rows.append([name, f"{us:.2f}", f"{1e6 / us:,.0f}"])
    return rows


# ---- 3. observability ------------------------------------------------------------


def observability_study(out: Path) -> tuple[list[list], list[Path], dict]:

    maps = [(name, observability_map(cam, sigma_px=1.0)) for name, cam in R.progress(cameras(), desc="maps")]
    rows = []
    for name, m in maps:
        for k, z in enumerate(m.z_m):
            cs, os_ = m.centroid_std_m[k], m.orientation_std_rad[k]
            unobs = int(np.isnan(cs).sum() - (~m.reachable[k]).sum())
            stats = [R.fmt_sci(float(f(v))) if np.isfinite(v).any() else "n/a"
                     for v in (cs, os_) for f in (np.nanmedian, np.nanmax)]
            rows.append([name, f"{z:.3f}", int(m.reachable[k].sum()), unobs, *stats])
    files = [EP.plot_observability(maps, f, out / f"observability_{f.split('_')[0]}.png")
             for f in ("centroid_std_m", "orientation_std_rad")]
    data = {f"{i}_{k}": getattr(m, k) for i, (_, m) in enumerate(maps)
            for k in ("x_m", "y_m", "z_m", "position_std_m", "centroid_std_m", "orientation_std_rad", "reachable")}
    np.savez_compressed(out / "observability_maps.npz", names=np.array([n for n, _ in maps]), **data)
    return rows, files, {"cameras": [n for n, _ in maps]}


# ---- CLI -------------------------------------------------------------------------


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=results_dir("estimator"), help=results_help("estimator"))
    parser.add_argument("--quick", action="store_true", help="40 poses, 5 s trajectories, fewer timing batches")
    parser.add_argument("--seed", type=int, default=0, help="seed of the one numpy Generator")
    parser.add_argument("--n-poses", type=int, default=200, help="workspace poses of the accuracy study")
    parser.add_argument("--draws", type=int, default=3, help="noise draws per pose and sigma (--quick: 1)")
    parser.add_argument("--camera-hz", type=float, default=100.0, help="camera frame rate of the filter study")
    parser.add_argument("--filter-sigma", type=float, default=1.0, help="edge-point noise (px) of the filter study")


def _emit(out: Path, stem: str, title: str, headers, rows, align=None) -> str:
    md = R.markdown_table(headers, rows, align)
    R.write_text(out / f"{stem}.md", f"## {title}\n\n{md}")
    R.write_csv(out / f"{stem}.csv", headers, rows)
    print(f"\n## {title}\n\n{md}")
    return md


def run(args: argparse.Namespace) -> int:

    n_poses = 40 if args.quick and args.n_poses == 200 else args.n_poses
    draws = 1 if args.quick and args.draws == 3 else args.draws
    if n_poses < 1 or draws < 1 or not args.camera_hz > 0 or not args.filter_sigma > 0:
        raise SystemExit("--n-poses, --draws, --camera-hz and --filter-sigma must be > 0")
    total = R.Stopwatch()
    out = R.ensure_dir(args.out)
    rng = np.random.default_rng(args.seed)
    print(R.cpu_summary())
    print(f"seed {args.seed}, {n_poses} poses, output {out}")
    phases, summary = {}, {"cpu": R.cpu_info(), "seed": args.seed, "quick": bool(args.quick)}

    with R.Stopwatch() as sw:
        poses = sample_workspace_poses(rng, n_poses)
        acc, it = accuracy_study(poses, rng, draws)
    phases["accuracy_s"] = sw.elapsed_s
    headers, rows = accuracy_table(acc)
    _emit(out, "accuracy", f"Accuracy vs the CRLB ({n_poses} workspace poses x {draws} noise draws per sigma; RMSE "
          "of |p - p_true| of B_1 (m) and of the geodesic angle (rad); CRLB = sqrt(mean trace); ratio = refined "
          "(points) / CRLB, +- its standard error)", headers, rows)
    print(f"\nrefined (points): {it['mean_iterations']:.2f} LM iterations on average (max {it['max_iterations']})")
    summary.update(accuracy=acc, iterations=it)

    with R.Stopwatch() as sw:
        speed = speed_study(poses[0], args.quick)
    phases["speed_s"] = sw.elapsed_s
    _emit(out, "speed", f"Speed ({R.cpu_summary()})", ("call", "time per call (us)", "calls/s"), speed, "lrr")
    summary["speed"] = speed

    with R.Stopwatch() as sw:
        obs_rows, files, obs_info = observability_study(out)
    phases["observability_s"] = sw.elapsed_s
    _emit(out, "observability", "Observability (CRLB at sigma = 1 px, home orientation, centroid x, y in "
          "+-100 mm of the device axis; std = sqrt(trace))",
          ("camera", "centroid z (m)", "reachable", "unobservable", "centroid std median (m)", "centroid std max (m)",
           "ori std median (rad)", "ori std max (rad)"), obs_rows)
    summary["observability"] = obs_info

    with R.Stopwatch() as sw:
        duration = 5.0 if args.quick else 10.0
        results = F.filter_study((1.0, 2.0 * math.pi), duration, args.camera_hz, args.filter_sigma,
                                 FILTER_SETTINGS, rng)
        for omega, t, true_x, runs in results:
            files.append(EP.plot_filter_tracking(t, true_x, runs, out / f"filter_tracking_w{omega:.2f}.png"))
    phases["filter_s"] = sw.elapsed_s
    _emit(out, "filter", f"Pose filter ({duration:g} s trajectories, camera {args.camera_hz:g} Hz, refined-points "
          f"frames at sigma = {args.filter_sigma:g} px, statistics after {F.WARMUP_S:g} s; lag > 0: behind truth)",
          F.FILTER_HEADERS, F.filter_rows(results), "llrrrrr")
    print("filter settings (accel_psd m^2/s^3, angular_accel_psd rad^2/s^3): "
          + ", ".join(f"{n} ({a:g}, {w:g})" for n, a, w in FILTER_SETTINGS))
    summary["filter"] = [{"omega_rad_s": o, "runs": [{k: getattr(r, k) for k in ("label", "pos_rmse_m", "ori_rmse_rad",
                                                                                "lag_pos_ms", "lag_ori_ms")}
                                                      for r in runs]} for o, _, _, runs in results]

    summary.update(phases_s=phases, runtime_s=total.elapsed_s, figures=[f.name for f in files])
    R.write_text(out / "summary.json", json.dumps(summary, indent=2, default=float))
    print(f"\nwrote {len(files)} figures, accuracy/speed/observability/filter .md/.csv, summary.json to {out}")
    print("phases: " + ", ".join(f"{k[:-2]} {v:.1f} s" for k, v in phases.items())
          + f"; total {total.elapsed_s:.1f} s")
    return 0
