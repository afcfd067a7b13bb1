"""Speed part of the ``vision`` benchmark: per-frame render / extraction / estimation times and the
env's steps/s, today's leg camera against the 512-facet links and v0's, in the same run
(see :mod:`agents.benchmark.vision`)."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # read once, when mujoco is imported (by mepam_env.sim, below)

import numpy as np  # noqa: E402

from mepam_env.sim import SimOptions  # noqa: E402
from mepam_env.vision import PinholeCamera, estimate_pose_from_lines, extract_leg_lines  # noqa: E402

from . import report as R  # noqa: E402

RESOLUTIONS = ((2048, 1536), (640, 480))

V0_CAMERA = PinholeCamera(roll_rad=0.0)
"""MEPaM-Haptic-v0's leg camera (no roll: leg 1's edges horizontal)."""
V0_RENDER = {"leg_camera_offsamples": 4, "leg_camera_scene": "all"}
"""v0's leg-camera rendering (``SimOptions`` fields): 4 multisamples, every part drawn."""
MAIN512_RENDER = {"leg_facet_tol_px": 0.0, "obs_leg_facets": 512}
"""The leg camera before the coarse link copies (``SimOptions`` fields): the 512-facet links at every
size and in the image observations (legs only, no multisampling, as today)."""

# ---- 3: speed ---------------------------------------------------------------------------


def _median_ms(fn, n: int, clock=time.perf_counter) -> float:
    """Median time (ms) of ``n`` calls on ``clock`` (wall: perf_counter; CPU: process_time, which counts
    llvmpipe's rasteriser threads too, or thread_time)."""
    ts = []
    for _ in range(n):
        t0 = clock()
        fn()
        ts.append(clock() - t0)
    return 1e3 * float(np.median(ts))


def lp_num_threads() -> str:
    """``LP_NUM_THREADS`` as set for this process (llvmpipe's rasteriser threads; unset: one per core)."""
    return os.environ.get("LP_NUM_THREADS", f"unset ({os.cpu_count()} cores)")


def frame_times(sim, poses, width: int, height: int) -> dict:
    """Median per-frame render, extraction (no prior / tracking) and estimation times of one simulator."""
    cam = sim.camera.scaled(width, height)
    frames = []
    for pose in poses:
        sim.set_pose(pose)
        sim.render_camera(width, height)  # warm-up (renderer creation, first frame)
        frames.append((pose, sim.render_camera(width, height)))
    render_ms, render_cpu_ms = [], []
    for pose, _ in frames:
        sim.set_pose(pose)
        render_ms.append(_median_ms(lambda: sim.render_camera(width, height), 3))
        render_cpu_ms.append(_median_ms(lambda: sim.render_camera(width, height), 3, time.process_time))
    extract_leg_lines(frames[0][1], cam)  # warm-up (JIT caches)
    det = float(np.median([_median_ms(lambda im=im: extract_leg_lines(im, cam), 3) for _, im in frames]))
    trk = float(np.median([_median_ms(lambda im=im, p=p: extract_leg_lines(im, cam, prior=p), 3)
                           for p, im in frames]))
    trk_cpu = float(np.median([_median_ms(lambda im=im, p=p: extract_leg_lines(im, cam, prior=p), 3,
                                          time.thread_time) for p, im in frames]))
    lines = extract_leg_lines(frames[0][1], cam).lines
    est_us = R.median_call_time_us(estimate_pose_from_lines, lines, cam, n_batches=10)
    rnd, rnd_cpu = float(np.median(render_ms)), float(np.median(render_cpu_ms))
    total = rnd + trk + est_us * 1e-3
    total_cpu = rnd_cpu + trk_cpu + est_us * 1e-3
    return {"render_ms": rnd, "render_cpu_ms": rnd_cpu, "extract_detect_ms": det, "extract_track_ms": trk,
            "extract_track_cpu_ms": trk_cpu, "estimate_us": est_us, "total_ms": total, "total_cpu_ms": total_cpu,
            "fps": 1e3 / total, "fps_cpu": 1e3 / total_cpu, "fps_without_render": 1e3 / (trk + est_us * 1e-3)}


SPEED_SETTINGS = ("today", "512-facet links", "v0")
"""Rows of the speed tables: today's leg camera, the same with the 512-facet links at every size
(:data:`MAIN512_RENDER`), v0's (:data:`V0_RENDER`, :data:`V0_CAMERA`)."""


def speed_study(sims: dict, poses, n_frames: int, rounds: int = 2) -> list[dict]:
    """Per resolution, each of ``sims`` (label -> simulator) timed in alternating rounds (best median of
    the rounds)."""
    out = []
    for width, height in RESOLUTIONS:
        best = {}
        for _ in range(rounds):
            for label, s in sims.items():
                t = frame_times(s, poses[:n_frames], width, height)
                prev = best.get(label)
                best[label] = t if prev is None else {k: min(prev[k], t[k]) if "fps" not in k else max(prev[k], t[k])
                                                      for k in t}
        for label in sims:
            out.append(dict(best[label], image=f"{width}x{height}", settings=label))
    return out


def _env_steps_per_s(kwargs: dict, settings: str, steps: int, seed: int = 0) -> "callable":
    """A closure timing ``steps`` random-action steps of the env with the leg camera of ``settings``
    (one of :data:`SPEED_SETTINGS`)."""
    import gymnasium as gym

    import mepam_env  # noqa: F401  (registers the env)

    v0 = settings == "v0"
    kw = dict(kwargs, camera=V0_CAMERA) if v0 else dict(kwargs)
    if settings == "512-facet links":
        kw["sim_options"] = SimOptions(**MAIN512_RENDER)
    # v1 for today's leg camera (v0's entry point sets v0's camera and rendering by default)
    env = gym.make("MEPaM-Haptic-v0" if v0 else mepam_env.ENV_ID, disable_env_checker=True, **kw)
    if v0:
        sim = env.unwrapped.sim
        sim.options = dataclasses.replace(sim.options, **V0_RENDER)  # read by every render
    env.reset(seed=seed)
    env.action_space.seed(seed)

    def loop(n):
        for _ in range(n):
            _, _, term, trunc, _ = env.step(env.action_space.sample())
            if term or trunc:
                env.reset()

    loop(max(10, steps // 10))  # warm-up

    def timed():
        t0 = time.perf_counter()
        loop(steps)
        return steps / (time.perf_counter() - t0)

    timed.close = env.close
    return timed


def env_speed_study(quick: bool, repeats: int = 5) -> list[dict]:
    """Steps/s with image observations and with vision_image for each of :data:`SPEED_SETTINGS`, in
    ``repeats`` interleaved rounds (today, 512-facet, v0, today, ...): per round the ratio today / v0
    and today / 512-facet; the median and the range over the rounds (the spread under load)."""
    cfgs = [("image obs 96x72", {"obs_mode": "image"}, 500 if quick else 2000),
            ("plucker / vision_image 640x480", {"pose_source": "vision_image"}, 100 if quick else 300)]
    out = []
    for label, kwargs, steps in cfgs:
        runs = {k: _env_steps_per_s(kwargs, k, steps) for k in SPEED_SETTINGS}
        rates = {k: [] for k in runs}
        for _ in range(2 if quick else repeats):
            for k, fn in runs.items():
                rates[k].append(fn())
        for fn in runs.values():
            fn.close()
        r = {k: np.asarray(v) for k, v in rates.items()}
        vs_v0, vs_512 = r["today"] / r["v0"], r["today"] / r["512-facet links"]
        out.append({"config": label, "rounds": len(vs_v0),
                    "today_steps_per_s": float(np.median(r["today"])),
                    "main512_steps_per_s": float(np.median(r["512-facet links"])),
                    "v0_steps_per_s": float(np.median(r["v0"])),
                    "ratio": float(np.median(vs_v0)), "ratio_min": float(vs_v0.min()), "ratio_max": float(vs_v0.max()),
                    "ratio_512": float(np.median(vs_512)), "ratio_512_min": float(vs_512.min()),
                    "ratio_512_max": float(vs_512.max())})
    return out


_RENDER_ONLY = r"""
import json, os, sys, time
os.environ.setdefault("MUJOCO_GL", "egl")
import numpy as np
from mepam_env.kinematics import sample_workspace_poses
from mepam_env.sim import MEPaMSim
sim = MEPaMSim()
out = {}
for w, h in json.loads(sys.argv[1]):
    ts = []
    for pose in sample_workspace_poses(np.random.default_rng(0), int(sys.argv[2])):
        sim.set_pose(pose)
        sim.render_camera(w, h)
        t0 = time.perf_counter(); sim.render_camera(w, h); ts.append(time.perf_counter() - t0)
    out[f"{w}x{h}"] = 1e3 * float(np.median(ts))
print(json.dumps(out))
"""


def render_single_thread_ms(n_frames: int) -> dict[str, float]:
    """Median render time (ms) per resolution with ``LP_NUM_THREADS=1`` (llvmpipe on one core)."""
    env = dict(os.environ, LP_NUM_THREADS="1", MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    root = Path(__file__).resolve().parents[2]
    env["PYTHONPATH"] = str(root) + os.pathsep + env.get("PYTHONPATH", "")
    try:
        res = subprocess.run([sys.executable, "-c", _RENDER_ONLY, json.dumps(RESOLUTIONS), str(n_frames)],
                             env=env, capture_output=True, text=True, timeout=600, check=True)
        return json.loads(res.stdout.strip().splitlines()[-1])
    except (subprocess.SubprocessError, ValueError, IndexError) as exc:  # report, never fail the benchmark
        print(f"single-thread render measurement failed: {exc}", file=sys.stderr)
        return {}


def speed_table(speed, render_1t) -> tuple[list[str], list[list]]:
    headers = ["image", "settings", "render wall (ms)", "render CPU, all threads (ms)",
               "render wall, llvmpipe 1 thread (ms)", "extract, no prior (ms)", "extract, tracking wall (ms)",
               "extract, tracking CPU (ms)", "estimate (us)", "render+track+estimate wall (ms)",
               "frames/s wall", "frames/s CPU", "frames/s without render"]
    rows = []
    for s in speed:
        r1 = render_1t.get(s["image"]) if s["settings"] == "today" else None
        rows.append([s["image"], s["settings"], f"{s['render_ms']:.1f}", f"{s['render_cpu_ms']:.1f}",
                     f"{r1:.1f}" if r1 else "n/a", f"{s['extract_detect_ms']:.2f}", f"{s['extract_track_ms']:.2f}",
                     f"{s['extract_track_cpu_ms']:.2f}", f"{s['estimate_us']:.1f}", f"{s['total_ms']:.1f}",
                     f"{s['fps']:.1f}", f"{s['fps_cpu']:.1f}", f"{s['fps_without_render']:.0f}"])
    return headers, rows


def speed_ratio_table(speed) -> tuple[list[str], list[list]]:
    """Today against v0 and against the 512-facet links, per image size: time ratios (their time /
    today's: > 1 is faster; wall, render also in CPU time) and the frame-rate ratio (wall)."""
    headers = ["image", "against", "render speed-up (wall)", "render speed-up (CPU)", "extract (no prior) speed-up",
               "extract (tracking) speed-up", "estimate speed-up", "frames/s today", "frames/s theirs",
               "frames/s ratio"]
    rows = []
    by = {(s["image"], s["settings"]): s for s in speed}
    for width, height in RESOLUTIONS:
        t = by[(f"{width}x{height}", "today")]
        for other in SPEED_SETTINGS[1:]:
            v = by[(f"{width}x{height}", other)]
            rows.append([f"{width}x{height}", other] + [f"{v[k] / t[k]:.2f}x" for k in
                        ("render_ms", "render_cpu_ms", "extract_detect_ms", "extract_track_ms", "estimate_us")]
                        + [f"{t['fps']:.1f}", f"{v['fps']:.1f}", f"{t['fps'] / v['fps']:.2f}x"])
    return headers, rows


def env_speed_table(env_speed) -> tuple[list[str], list[list]]:
    headers = ["env (1 kHz control)", "rounds", "steps/s today", "real-time factor today", "steps/s 512-facet links",
               "steps/s v0 settings", "ratio to v0 (median, range)", "ratio to 512-facet links (median, range)"]
    return headers, [[e["config"], str(e["rounds"]), f"{e['today_steps_per_s']:,.0f}",
                      f"{e['today_steps_per_s'] / 1e3:.2f}", f"{e['main512_steps_per_s']:,.0f}",
                      f"{e['v0_steps_per_s']:,.0f}",
                      f"{e['ratio']:.2f}x ({e['ratio_min']:.2f}-{e['ratio_max']:.2f})",
                      f"{e['ratio_512']:.2f}x ({e['ratio_512_min']:.2f}-{e['ratio_512_max']:.2f})"]
                     for e in env_speed]
