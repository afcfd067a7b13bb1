"""``python -m agents.benchmark integrity --tracked``: the tracking gate on sequences of real motion.

Trajectories: the true platform pose at every camera frame (250 Hz) of env episodes (oracle pose
source, zero action) of every scripted profile in free space and against the wall, incl. the fastest
(``band_limited_random``: 0.48 m/s, 16 m/s^2 at the vertices). Each frame is estimated as the env's
camera sources do (closed form, the assembly mode nearest the last accepted estimate) and passed to
:class:`~mepam_env.control.tracking_gate.TrackingGate` with the noise model's ``noise_m``.

* clean: every frame clean, per noise model: single-frame false alarms (the chi-square gate) and
  the gate's false alarms (rejections of clean frames);
* corrupted: single-frame corruptions (``integrity.corrupt_lines`` kinds, paper noise) injected at
  random frames (probability ``CORRUPT_P``, never two in a row) of the trajectories, the track
  going on through them; per kind, ok=True with error > ``--bad-mm`` without and with the gate;
* image: rendered 640 x 480 frames, ``HISTORY`` clean frames through extraction and the gate, then
  the next frame corrupted by each image kind (the same track state for every kind).
"""

from __future__ import annotations

import copy
import math

import numpy as np

from mepam_env.control.tracking_gate import TrackingGate, TrackingGateParams, vertex_noise_m
from mepam_env.vision import leg_edge_lines
from mepam_env.vision.camera import DEFAULT_CAMERA
from mepam_env.vision.closed_form import LineEstimator, line_sigma_for_noise

from .report import markdown_table

FRAME_STEPS = 4  # 1 kHz control, 250 Hz camera
CORRUPT_P = 0.15
HISTORY = 6


def record_trajectories(profiles, tasks, duration_s: float, seed: int) -> list[tuple[str, np.ndarray, list]]:
    """(label, frame times (s), true poses) per (profile, task) episode."""
    import gymnasium as gym

    import mepam_env  # noqa: F401  (registers the env)

    out = []
    for prof in profiles:
        for task in tasks:
            env = gym.make(mepam_env.ENV_ID, pose_source="oracle", task=task, profile=prof,
                           episode_length_s=duration_s, disable_env_checker=True).unwrapped
            env.reset(seed=seed)
            times, poses = [0.0], [env.physics.platform_pose()]
            for k in range(1, int(round(duration_s * 1000)) + 1):
                _, _, term, trunc, _ = env.step(np.zeros(6))
                if k % FRAME_STEPS == 0:
                    times.append(k * 1e-3)
                    poses.append(env.physics.platform_pose())
                if term or trunc:
                    break
            env.close()
            out.append((f"{prof}/{task}", np.array(times), poses))
    return out


def _err(b: np.ndarray, pose) -> float:
    return float(np.max(np.linalg.norm(b - pose.vertices(), axis=1)))


def clean_rows(trajs, noises: dict, rng: np.random.Generator) -> list[list]:
    cam = DEFAULT_CAMERA
    rows = []
    for name, noise in noises.items():
        est = LineEstimator(cam, None, line_sigma_for_noise(noise))
        n = single_fail = gate_rej = reacq = wrong_rej = 0
        for _, times, poses in trajs:
            gate = TrackingGate(TrackingGateParams(noise_m=vertex_noise_m(noise)))
            held = poses[0].vertices()
            gate.reset(times[0], held)
            for t, pose in zip(times[1:], poses[1:]):
                n += 1
                est.estimate(leg_edge_lines(pose, cam, noise=noise, rng=rng), held)
                if not est.ok:
                    single_fail += 1
                    continue
                if gate.check(t, est.vertices):
                    held = est.vertices.copy()
                    reacq += gate.reason == "reacquired"
                else:
                    gate_rej += 1
                    wrong_rej += _err(est.vertices, pose) > 5e-3
        ok = n - single_fail - gate_rej
        rows.append([f"clean, {name}", n, f"{100 * single_fail / n:.3f} %", f"{100 * gate_rej / n:.3f} %",
                     wrong_rej, reacq, f"{100 * ok / n:.3f} %"])
    return rows


def corrupted_rows(trajs, kinds, corrupt, segments, passes: int, bad_m: float, rng: np.random.Generator,
                   p_corrupt: float = CORRUPT_P):
    cam = DEFAULT_CAMERA
    est = LineEstimator(cam)  # paper noise: the default line_sigma_px
    stats = {k: [0, 0, 0, 0, 0] for k in kinds}  # N, single ok, silent single, gated ok, silent gated
    for _ in range(passes):
        for _, times, poses in trajs:
            gate = TrackingGate(TrackingGateParams(noise_m=vertex_noise_m("paper")))
            held = poses[0].vertices()
            gate.reset(times[0], held)
            last_corrupt = True
            for j in range(1, len(times)):
                pose, t = poses[j], times[j]
                lines = leg_edge_lines(pose, cam, noise="paper")
                kind = None
                if j > HISTORY and not last_corrupt and rng.random() < p_corrupt:
                    kind = kinds[int(rng.integers(len(kinds)))]
                    lines = corrupt(kind, lines, segments(pose, cam), rng)
                last_corrupt = kind is not None
                est.estimate(lines, held)
                single = est.ok
                err = _err(est.vertices, pose) if single else math.nan
                gated = single and gate.check(t, est.vertices)
                if gated:
                    held = est.vertices.copy()
                if kind is not None:
                    _tally(stats[kind], single, gated, err > bad_m)
    return stats


def image_stats(trajs, image_kinds, paint, n_samples: int, bad_m: float, rng: np.random.Generator):
    from mepam_env.sim import MEPaMSim
    from mepam_env.vision import extract_leg_lines

    icam = DEFAULT_CAMERA.scaled(640, 480)
    est = LineEstimator(icam)
    stats = {k: [0, 0, 0, 0, 0] for k in image_kinds}
    with MEPaMSim() as sim:
        for _ in range(n_samples):
            _, times, poses = trajs[int(rng.integers(len(trajs)))]
            k = int(rng.integers(HISTORY + 1, len(times)))
            gate = TrackingGate(TrackingGateParams(noise_m=vertex_noise_m("image")))
            held = poses[k - HISTORY - 1].vertices()
            gate.reset(times[k - HISTORY - 1], held)
            for j in range(k - HISTORY, k):  # the clean frames before: the track
                sim.set_pose(poses[j])
                ext = extract_leg_lines(sim.render_camera(640, 480), icam)
                if ext.ok and est.estimate(ext.lines, held) == 0 and gate.check(times[j], est.vertices):
                    held = est.vertices.copy()
            sim.set_pose(poses[k])
            img = sim.render_camera(640, 480)
            for kind in image_kinds:
                g = copy.deepcopy(gate)
                ext = extract_leg_lines(paint(kind, img, poses[k], icam, rng), icam)
                single = bool(ext.ok) and est.estimate(ext.lines, held) == 0
                err = _err(est.vertices, poses[k]) if single else math.nan
                gated = single and g.check(times[k], est.vertices)
                _tally(stats[kind], single, gated, err > bad_m)
    return stats


def _tally(s: list, single: bool, gated: bool, bad: bool) -> None:
    """Count one corrupted input into ``s`` = [N, ok without gate, ok and bad, ok with gate, ok and bad]."""
    s[0] += 1
    s[1] += single
    s[2] += single and bad
    s[3] += gated
    s[4] += gated and bad


def _pct(a: int, n: int) -> str:
    return f"{100.0 * a / max(n, 1):.3f} %"


def corruption_table(stats: dict, bad_mm: float, label: str) -> tuple[str, int, int]:
    headers = ["input", "N", "ok, no gate", f"ok & err > {bad_mm:g} mm, no gate", "ok, gate",
               f"ok & err > {bad_mm:g} mm, gate"]
    rows, tot, tot_silent = [], 0, 0
    for kind, (n, s_ok, s_bad, g_ok, g_bad) in stats.items():
        if kind == "clean":
            rows.append([f"{label}: clean (false alarms)", n, _pct(s_ok, n), s_bad, _pct(g_ok, n), g_bad])
            continue
        tot += n
        tot_silent += g_bad
        rows.append([f"{label}: {kind}", n, _pct(s_ok, n), f"{s_bad} ({_pct(s_bad, n)})", _pct(g_ok, n),
                     f"{g_bad} ({_pct(g_bad, n)})"])
    return markdown_table(headers, rows), tot, tot_silent


def run_tracked(args, kinds, corrupt, segments, image_kinds, paint, clean_noises) -> int:
    import time

    from mepam_env.haptics import list_profiles

    t0 = time.perf_counter()
    rng = np.random.default_rng(args.seed)
    quick = args.quick
    profiles = ["band_limited_random", "chirp"] if quick else list_profiles()
    trajs = record_trajectories(profiles, ["free", "wall"], 1.0 if quick else args.duration_s, args.seed)
    n_frames = sum(len(t) - 1 for _, t, _ in trajs)
    print(f"Tracked integrity: {len(trajs)} episodes ({', '.join(profiles)} x free/wall), {n_frames} frames at "
          f"250 Hz; gate {TrackingGateParams()} (noise_m per noise model: tracking_gate.vertex_noise_m)")
    headers = ["sequence", "frames", "single-frame false alarms", "gate false alarms",
               "of which err > 5 mm", "re-acquisitions", "ok"]
    print(markdown_table(headers, clean_rows(trajs, clean_noises, rng)))
    bad_m = args.bad_mm * 1e-3
    passes = 1 if quick else args.passes
    stats = corrupted_rows(trajs, kinds, corrupt, segments, passes, bad_m, rng)
    table, tot, silent = corruption_table(stats, args.bad_mm, "lines")
    print()
    print(table)
    if args.n_renders:
        istats = image_stats(trajs, image_kinds, paint, 4 if quick else args.n_renders, bad_m, rng)
        itable, itot, isilent = corruption_table(istats, args.bad_mm, "image")
        tot, silent = tot + itot, silent + isilent
        print()
        print(itable)
    print(f"\nall corrupted inputs: {tot}, ok=True with error > {args.bad_mm:g} mm through the gate: {silent} "
          f"({_pct(silent, tot)}); {time.perf_counter() - t0:.0f} s")
    return 0
