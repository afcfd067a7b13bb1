"""``device-errors`` mode: encoder + FK vs vision on devices that are not the nominal model (DESIGN.md 7).

For each error class alone (at its ``typical`` 1-sigma magnitude) and for the ``typical`` and
``worn`` presets: ``--devices`` devices drawn (device k from seed ``seed + k``, so every
class perturbs the same underlying draws) x ``--poses`` static workspace poses, each the TRUE
pose of the true device. Estimates, both with the NOMINAL model only:

* ``encoder``: true motor angles (IK of the true device) -> encoders (true offsets, 14-bit
  quantisation) -> nominal forward kinematics (mode nearest the truth);
* ``vision``: analytic edge lines of the TRUE legs in the TRUE camera (``device.true_edge_lines``)
  -> noise (``none``, the paper's 1-px model, Gaussian 0.3 px) -> closed-form estimator with the
  NOMINAL camera and model.

Errors: handle (platform centroid) position, m, and rotation angle, rad; median and p90.
The ``none`` row is the noise floor of each estimate on the nominal device; belt
compliance, backlash and clearances depend on the loads and act in the simulation
(``device.transmission``, ``sim.play``), so this kinematic table leaves them out (the presets'
rows here have them off in effect: no torques); friction does not act in a static study.
``--haptic`` (:mod:`.device_errors_haptic`) and ``--step-cost`` (:mod:`.device_errors_cost`)
measure them in the simulation. Also measured: Newton FK accuracy against an independent
least-squares solve and its speed, and the cost of a new device at reset.

Outputs in ``--out``: ``device_errors.md``, ``device_errors.csv``, ``device_errors.png``,
``summary.json``; with ``--reset-only``, ``reset_overhead.md`` (a default episode's wall time
against ``reset`` with and without a new device).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from mepam_env.device import DeviceErrors, Encoders, TrueDevice, true_edge_lines
from mepam_env.device.errors import ERROR_CLASSES, LOAD_DEPENDENT, PRESETS
from mepam_env.kinematics import KinematicsError, forward_kinematics, inverse_kinematics, sample_workspace_poses
from mepam_env.params import DEFAULT_PARAMS
from mepam_env.pose import Pose
from mepam_env.vision.closed_form import LineEstimator

from . import report as R

STUDY_CLASSES = tuple(c for c in ERROR_CLASSES if c not in LOAD_DEPENDENT and c != "friction")
"""Classes in the table (``geometry`` = ``leg_chain`` + ``platform``); the load-dependent classes
(belt, backlash, clearances) need the joint loads: ``python -m agents.benchmark calibration`` and
``docs/device_errors.md`` measure them in the simulation."""
NOISES = {"none": "none", "paper": "paper", "gauss0.3": ("gaussian", 0.3)}
ESTIMATES = ("encoder",) + tuple(f"vision_{k}" for k in NOISES)


def study_rows() -> list[tuple[str, DeviceErrors]]:
    """(label, errors): the noise floor, each class alone at its typical magnitude, the presets."""
    typ = PRESETS["typical"]
    return [("none", PRESETS["none"])] + [(c, typ.only(c)) for c in STUDY_CLASSES] + \
        [("typical", typ), ("worn", PRESETS["worn"])]


def _rot_angle(r: np.ndarray) -> float:
    return float(np.arccos(np.clip(0.5 * (np.trace(r) - 1.0), -1.0, 1.0)))


def pose_errors(device: TrueDevice, poses: list[Pose], rng: np.random.Generator,
                noises: dict | None = None) -> dict[str, np.ndarray]:
    """Per estimate, (n, 2) [centroid position error m, rotation error rad] over the poses the true
    device reaches (unreachable poses are skipped; failed estimates are NaN rows)."""
    p = DEFAULT_PARAMS
    noises = NOISES if noises is None else noises
    enc = Encoders(device)
    est = LineEstimator(device.nominal_camera, p)
    out = {k: [] for k in ("encoder",) + tuple(f"vision_{k}" for k in noises)}
    for pose in poses:
        try:
            q = inverse_kinematics(pose, device.geometry)
        except KinematicsError:
            continue
        c_true = pose.centroid(device.geometry)
        try:
            x = forward_kinematics(enc.read(q), p, near=pose)
            out["encoder"].append([np.linalg.norm(x.centroid(p) - c_true), _rot_angle(x.rotation.T @ pose.rotation)])
        except KinematicsError:
            out["encoder"].append([np.nan, np.nan])
        near = pose.vertices(p)
        for name, noise in noises.items():
            lines = true_edge_lines(device, pose, noise, rng)
            if lines is not None:
                est.estimate(lines, near)
            if lines is None or not est.ok:
                out[f"vision_{name}"].append([np.nan, np.nan])
                continue
            c = est.vertices[0] + est.rotation @ p.centroid_local()
            out[f"vision_{name}"].append([np.linalg.norm(c - c_true), _rot_angle(est.rotation.T @ pose.rotation)])
    return {k: np.array(v, dtype=float).reshape(-1, 2) for k, v in out.items()}


def class_errors(errors: DeviceErrors, n_devices: int, poses: list[Pose], seed: int,
                 noises: dict | None = None) -> dict[str, np.ndarray]:
    """:func:`pose_errors` pooled over ``n_devices`` devices (device k drawn from ``seed + k``)."""
    pooled: dict[str, list] = {}
    for k in range(n_devices):
        dev = errors.sample(np.random.default_rng(seed + k))
        res = pose_errors(dev, poses, np.random.default_rng(10_000 + seed + k), noises)
        for name, v in res.items():
            pooled.setdefault(name, []).append(v)
    return {k: np.concatenate(v) for k, v in pooled.items()}


def _stats(v: np.ndarray) -> dict[str, float]:
    ok = v[np.all(np.isfinite(v), axis=1)]
    if len(ok) == 0:
        return {"med_m": np.nan, "p90_m": np.nan, "med_rad": np.nan, "p90_rad": np.nan, "failed": len(v)}
    return {"med_m": float(np.median(ok[:, 0])), "p90_m": float(np.percentile(ok[:, 0], 90)),
            "med_rad": float(np.median(ok[:, 1])), "p90_rad": float(np.percentile(ok[:, 1], 90)),
            "failed": int(len(v) - len(ok))}


# ---- FK accuracy / speed and reset cost ---------------------------------------------------
def _best_call_time_us(fn, n: int = 500, batches: int = 40) -> float:
    """Fastest batch mean (us) of ``fn()``: the figure least affected by other processes."""
    fn()
    best = float("inf")
    for _ in range(batches):
        t = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t) / n)
    return best * 1e6


def fk_check(n_devices: int = 5, n_poses: int = 20, seed: int = 0) -> dict:
    """Newton FK of typical devices vs scipy least_squares on a pose parametrisation, and speed."""
    from scipy.optimize import least_squares
    from scipy.spatial.transform import Rotation

    from mepam_env.kinematics import _device_kernels as DK
    from mepam_env.kinematics import leg_points
    from mepam_env.kinematics.device import device_forward_status, home_vertices_of, seed_vector

    worst_ref = worst_truth = 0.0
    iters = []
    poses = sample_workspace_poses(np.random.default_rng(seed), n_poses)
    for k in range(n_devices):
        g = PRESETS["typical"].sample(np.random.default_rng(seed + k)).geometry
        o, x_ax, _, z_ax = g.leg_frames()
        loc = g.platform_vertices
        for pose in poses:
            try:
                q = inverse_kinematics(pose, g)
            except KinematicsError:
                continue
            st, b, _, _ = device_forward_status(q, g)
            if st != DK.OK:
                raise RuntimeError(f"FK failed on a reachable pose: status {st}")
            a = leg_points(q, g)

            def res(xv, a=a):
                bb = xv[:3] + loc @ Rotation.from_rotvec(xv[3:]).as_matrix().T
                d = bb - a
                return np.concatenate([np.einsum("ij,ij->i", d, x_ax), np.einsum("ij,ij->i", d, z_ax)])

            x0 = np.concatenate([pose.position + 1e-3, Rotation.from_matrix(pose.rotation).as_rotvec() + 1e-3])
            sol = least_squares(res, x0, xtol=1e-15, ftol=1e-15, gtol=1e-15, method="lm")
            bref = sol.x[:3] + loc @ Rotation.from_rotvec(sol.x[3:]).as_matrix().T
            worst_ref = max(worst_ref, float(np.abs(bref - b).max()))
            worst_truth = max(worst_truth, float(np.abs(pose.vertices(g) - b).max()))
    g = PRESETS["typical"].sample(np.random.default_rng(seed)).geometry
    q = inverse_kinematics(poses[0], g)
    dg, gs, hb = g.packed(), seed_vector(g), np.ascontiguousarray(home_vertices_of(g))
    b, rot, lo = np.empty((3, 3)), np.empty((3, 3)), np.empty(3)
    kernel_us = R.median_call_time_us(lambda: DK.forward_newton(q, dg, gs, hb, False, b, rot, lo))
    kernel_best_us = _best_call_time_us(lambda: DK.forward_newton(q, dg, gs, hb, False, b, rot, lo))
    wrapper_us = R.median_call_time_us(lambda: device_forward_status(q, g))
    from mepam_env.kinematics import _kernels as KK
    gn = DEFAULT_PARAMS.geometry_vector()
    nominal_us = R.median_call_time_us(lambda: KK.forward_near(q, gn, hb, False, b, rot))
    nominal_best_us = _best_call_time_us(lambda: KK.forward_near(q, gn, hb, False, b, rot))
    a, y = np.empty((3, 3)), np.empty((3, 3))
    DK.leg_axes(q, dg, a, y)
    bm, lm, kz = np.empty((4, 3, 3)), np.empty((4, 3)), np.empty(4)
    KK.forward_from_points(a, gs, bm, lm, kz)
    l0 = np.array([(bm[0, i] - a[i]) @ y[i] for i in range(3)])
    iters = int(DK.newton_lengths(a, y, dg, l0))
    return {"fk_vs_least_squares_max_m": worst_ref, "fk_vs_ik_truth_max_m": worst_truth,
            "fk_kernel_us": kernel_us, "fk_wrapper_us": wrapper_us,
            "nominal_closed_form_kernel_us": nominal_us, "fk_kernel_best_us": kernel_best_us,
            "nominal_closed_form_kernel_best_us": nominal_best_us, "newton_iterations": iters}


def reset_cost(repeats: int = 5) -> dict:
    """Wall time of a new device: MjSpec rebuild vs in-place edit (apply_device + reset)."""
    from mepam_env.sim import MEPaMSim
    from mepam_env.sim.device import apply_device

    t = time.perf_counter()
    MEPaMSim(device=PRESETS["typical"].sample(np.random.default_rng(0))).close()
    rebuild_s = time.perf_counter() - t
    sim = MEPaMSim()
    ts = []
    for k in range(repeats):
        t = time.perf_counter()
        apply_device(sim, PRESETS["typical"].sample(np.random.default_rng(k)))
        sim.reset()
        ts.append(time.perf_counter() - t)
    sim.close()
    return {"rebuild_s": rebuild_s, "sample_apply_reset_s": float(np.median(ts))}


def env_reset_overhead(n_resets: int = 5) -> dict:
    """Default env (vision source, paper noise, 2 s): wall time of one zero-action episode, and of
    ``reset`` with ``device_errors="none"`` vs ``"typical"`` (a new device each reset)."""
    from mepam_env.env.mepam_haptic import MEPaMHapticEnv

    out = {}
    for de in ("none", "typical"):
        env = MEPaMHapticEnv(device_errors=de)
        env.reset(seed=0)
        if de == "none":
            t = time.perf_counter()
            done = False
            while not done:
                _, _, term, trunc, _ = env.step(np.zeros(6))
                done = term or trunc
            out["episode_s"] = time.perf_counter() - t
        ts = []
        for k in range(n_resets):
            t = time.perf_counter()
            env.reset(seed=1 + k)
            ts.append(time.perf_counter() - t)
        out[f"reset_{de}_s"] = float(np.median(ts))
        env.close()
    out["overhead_share"] = (out["reset_typical_s"] - out["reset_none_s"]) / out["episode_s"]
    return out


# ---- command line -----------------------------------------------------------------------
def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("results/device_errors"), help="output directory")
    parser.add_argument("--quick", action="store_true", help="5 devices x 10 poses")
    parser.add_argument("--devices", type=int, default=20, help="devices per row")
    parser.add_argument("--poses", type=int, default=50, help="static workspace poses per device")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--reset-only", action="store_true", help="only the env reset overhead")
    parser.add_argument("--haptic", action="store_true",
                        help="only the wall rendered through each pose source, none vs typical devices "
                             "(--devices devices, default 20; try 5)")
    parser.add_argument("--step-cost", action="store_true",
                        help="only the step cost of the load-dependent errors (steps per CPU-s, none vs typical)")


def run(args: argparse.Namespace) -> int:
    n_dev, n_pose = (5, 10) if args.quick else (args.devices, args.poses)
    out = R.ensure_dir(args.out)
    if args.haptic:
        from .device_errors_haptic import haptic_rows, haptic_table
        rows = haptic_rows(devices=5 if args.quick else args.devices)
        text = haptic_table(rows) + f"\n\n{R.cpu_summary()}\n"
        R.write_text(out / "haptic.md", text)
        R.write_csv(out / "haptic.csv", list(rows[0]), [list(r.values()) for r in rows])
        print(text)
        return 0
    if args.step_cost:
        from .device_errors_cost import step_cost, step_cost_text
        text = step_cost_text(step_cost()) + f"\n{R.cpu_summary()}\n"
        R.write_text(out / "step_cost.md", text)
        print(text)
        return 0
    if args.reset_only:
        ro = env_reset_overhead()
        text = (f"Default episode (2 s, vision, paper noise, zero action): {ro['episode_s']:.2f} s wall; reset "
                f"{ro['reset_none_s'] * 1e3:.1f} ms with device_errors='none', {ro['reset_typical_s'] * 1e3:.1f} ms "
                f"with 'typical' (new device each reset): overhead {100 * ro['overhead_share']:.2f} % of the "
                f"episode.\n\n{R.cpu_summary()}\n")
        R.write_text(out / "reset_overhead.md", text)
        print(text)
        return 0
    poses = sample_workspace_poses(np.random.default_rng(args.seed + 777), n_pose)
    results = {}
    rows = []
    for label, errors in R.progress(study_rows(), "device-errors"):
        res = class_errors(errors, n_dev, poses, args.seed)
        results[label] = {k: _stats(v) for k, v in res.items()}
        row = [label]
        for est in ESTIMATES:
            s = results[label][est]
            row += [s["med_m"], s["p90_m"], s["med_rad"], s["p90_rad"]]
        rows.append(row)
    headers = ["errors"] + [f"{e} {q}" for e in ESTIMATES for q in ("med m", "p90 m", "med rad", "p90 rad")]
    R.write_csv(out / "device_errors.csv", headers, rows)
    md_headers = ["errors"] + [f"{e} med / p90 (mm)" for e in ESTIMATES] + ["encoder / vision_none med (mrad)"]
    md_rows = []
    for label in results:
        cells = [label]
        for est in ESTIMATES:
            s = results[label][est]
            cells.append(f"{s['med_m'] * 1e3:.3g} / {s['p90_m'] * 1e3:.3g}")
        cells.append(f"{results[label]['encoder']['med_rad'] * 1e3:.3g} / "
                     f"{results[label]['vision_none']['med_rad'] * 1e3:.3g}")
        md_rows.append(cells)
    fk = fk_check(min(n_dev, 10), min(n_pose, 50), args.seed)
    rc = reset_cost(min(n_dev, 10))
    text = (f"Handle position error (mm), median / p90 over {n_dev} devices x {n_pose} poses per row "
            f"(class alone at its typical 1-sigma; `none` = noise floor).\n\n"
            + R.markdown_table(md_headers, md_rows)
            + f"\n\nNewton FK (typical devices): max vertex error vs scipy least_squares "
              f"{fk['fk_vs_least_squares_max_m']:.2g} m, vs the IK truth {fk['fk_vs_ik_truth_max_m']:.2g} m; "
              f"{fk['newton_iterations']} Newton iterations; {fk['fk_kernel_us']:.3g} us per kernel call "
              f"(median; fastest batch {fk['fk_kernel_best_us']:.3g} us), "
              f"{fk['fk_wrapper_us']:.3g} us through the Python wrapper (nominal closed-form kernel on the same "
              f"machine: {fk['nominal_closed_form_kernel_us']:.3g} us median, "
              f"{fk['nominal_closed_form_kernel_best_us']:.3g} us fastest; shared CPU).\n\n"
              f"New device: MjSpec rebuild {rc['rebuild_s'] * 1e3:.0f} ms; sample + in-place edit + reset "
              f"{rc['sample_apply_reset_s'] * 1e3:.2f} ms.\n\n{R.cpu_summary()}\n")
    R.write_text(out / "device_errors.md", text)
    R.write_text(out / "summary.json", json.dumps({"rows": results, "fk": fk, "reset": rc, "devices": n_dev,
                                                   "poses": n_pose, "quick": bool(args.quick)}, indent=1))
    from .device_errors_plots import plot_errors
    plot_errors(results, out / "device_errors.png", n_dev, n_pose)
    print(text)
    return 0
