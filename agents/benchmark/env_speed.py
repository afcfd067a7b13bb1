"""``env`` mode: simulation speed of MEPaM-Haptic-v0 vs Gymnasium's Reacher-v5, and a robustness sweep.

Speed: every configuration is built with ``gymnasium.make(id, disable_env_checker=True, **kwargs)``
(so both environments carry the same wrappers), reset with a seed, warmed up, then timed over
``n`` steps of ``action_space.sample()`` with a reset whenever an episode ends (the reset is
inside the timed loop). Steps/s is the best of several repeats; the MEPaM reference
configuration (plucker observations, 1 kHz, vision pose source, default 'paper' noise) and
Reacher-v5 are timed alternately, repeat by repeat, so that machine load hits both alike.
The real-time factor is steps/s divided by the control rate (1 kHz: 1 step = 1 ms simulated).

Robustness: random-action steps split over obs modes x action modes (pose sources rotated
across the cells, each env drawing its task from all virtual environments and its profile
from all user profiles per episode; 0.5 s episodes). Counts non-finite values in observations, rewards and
the info wrenches, uncaught exceptions (the env is rebuilt after one) and terminations by
``info["termination"]`` reason.
"""

from __future__ import annotations

import argparse
import json
import math
import time
import traceback
from collections import Counter
from pathlib import Path

import numpy as np

import mepam_env  # noqa: F401  (registers MEPaM-Haptic-v0 for gym.make)
from mepam_env.env import MEPaMHapticEnv
from mepam_env.haptics import DEFAULT_CONTROL_DT_S, list_profiles, list_virtual_envs

from ..paths import results_dir, results_help
from ..runs import make_env
from . import report as R
from .optional import has_image_extraction

TARGET_STEPS_PER_S = 10_000.0
TARGET_RATIO = 0.4
MEPAM_ID = mepam_env.ENV_ID
REFERENCE_ID = "Reacher-v5"
CONTROL_HZ = 1.0 / DEFAULT_CONTROL_DT_S
"""The env's default control rate (1 kHz: 1 step = 1 ms simulated)."""


def speed_configs(quick: bool, steps: int | None = None) -> list[dict]:
    """(label, id, kwargs, steps per repeat, repeats) of the speed table; the first two are the pair.

    ``steps``: steps per repeat of the pair (default 20,000; quick 2,000); the others scale from it.
    """
    n, r = (2_000, 2) if quick else (20_000, 3)
    n = steps or n
    cfg = [
        ("MEPaM plucker / vision (paper)", MEPAM_ID, {}, n, r),
        (REFERENCE_ID, REFERENCE_ID, {}, n, r),
        ("MEPaM plucker / oracle", MEPAM_ID, {"pose_source": "oracle"}, max(1, n // 2), r),
        ("MEPaM plucker / encoder", MEPAM_ID, {"pose_source": "encoder"}, max(1, n // 2), r),
        ("MEPaM plucker / vision (gaussian 1 px)", MEPAM_ID, {"noise": ("gaussian", 1.0)}, max(1, n // 4), r),
        ("MEPaM state / vision (paper)", MEPAM_ID, {"obs_mode": "state"}, max(1, n // 2), r),
        ("MEPaM image 96x72 / vision (paper)", MEPAM_ID, {"obs_mode": "image"}, max(1, n // 10), 2),
    ]
    if has_image_extraction():
        cfg.append(("MEPaM plucker / vision_image 640x480", MEPAM_ID, {"pose_source": "vision_image"},
                    max(20, n // 40), 2))
    return [dict(label=a, id=b, kwargs=c, steps=d, repeats=e) for a, b, c, d, e in cfg]


class SpeedRun:
    """One environment, warmed up, timed repeat by repeat (:meth:`time_once`)."""

    def __init__(self, env_id: str, kwargs: dict, seed: int = 0, warmup: int = 200) -> None:
        self.env = make_env(env_id, disable_env_checker=True, **kwargs)
        self.env.reset(seed=seed)
        self.env.action_space.seed(seed)
        self.best_s_per_step = math.inf
        self.resets = 0
        self._loop(warmup)

    def _loop(self, n: int) -> None:
        env, sample = self.env, self.env.action_space.sample
        for _ in range(n):
            _, _, term, trunc, _ = env.step(sample())
            if term or trunc:
                env.reset()
                self.resets += 1

    def time_once(self, n: int) -> float:
        t0 = time.perf_counter()
        self._loop(n)
        dt = (time.perf_counter() - t0) / n
        self.best_s_per_step = min(self.best_s_per_step, dt)
        return 1.0 / dt

    @property
    def steps_per_s(self) -> float:
        return 1.0 / self.best_s_per_step

    def close(self) -> None:
        self.env.close()


def measure_speed(configs: list[dict], seed: int = 0) -> list[dict]:
    """Best-of-repeats steps/s per configuration; the first two configs are timed alternately."""
    out = []
    pair = [SpeedRun(c["id"], c["kwargs"], seed) for c in configs[:2]]
    for _ in range(configs[0]["repeats"]):
        for run, c in zip(pair, configs[:2]):
            run.time_once(c["steps"])
    runs = list(zip(configs[:2], pair))
    for c in R.progress(configs[2:], "env speed"):
        run = SpeedRun(c["id"], c["kwargs"], seed, warmup=max(1, min(200, c["steps"] // 4)))
        for _ in range(c["repeats"]):
            run.time_once(c["steps"])
        runs.append((c, run))
    for c, run in runs:
        sps = run.steps_per_s
        rtf = sps / CONTROL_HZ if c["id"] == MEPAM_ID else float("nan")
        out.append({"config": c["label"], "steps_per_s": sps, "real_time_factor": rtf,
                    "steps_per_repeat": c["steps"], "repeats": c["repeats"]})
        run.close()
    return out


# ---- robustness sweep ------------------------------------------------------------------

OBS_MODES = ("plucker", "state", "image")
ACTION_MODES = ("residual", "wrench", "torque")
SOURCES = ("vision", "encoder", "oracle")
SWEEP_EPISODE_S = 0.5
"""Short episodes, so that each cell draws many (task, profile) pairs."""


def sweep_cells(total_steps: int) -> list[dict]:
    """obs mode x action mode cells; the pose source rotates so each (obs, source) pair appears once."""
    cells = [(o, a, SOURCES[(i + j) % 3]) for i, o in enumerate(OBS_MODES) for j, a in enumerate(ACTION_MODES)]
    per, extra = divmod(max(total_steps, len(cells)), len(cells))
    return [dict(obs_mode=o, action_mode=a, pose_source=s, steps=per + (k < extra))
            for k, (o, a, s) in enumerate(cells)]


def _nonfinite(x) -> int:
    if isinstance(x, dict):
        return sum(_nonfinite(v) for v in x.values())
    a = np.asarray(x)
    return int(a.size - np.isfinite(a).sum()) if a.dtype.kind == "f" else 0


def run_sweep_cell(cell: dict, seed: int) -> dict:
    """Random actions on one cell; returns counts (see the module docstring)."""
    kwargs = dict(obs_mode=cell["obs_mode"], action_mode=cell["action_mode"], pose_source=cell["pose_source"],
                  task=tuple(list_virtual_envs()), profile=tuple(list_profiles()), episode_length_s=SWEEP_EPISODE_S)
    res = {"nan_obs": 0, "nan_reward": 0, "nan_info": 0, "exceptions": 0, "episodes": 0, "steps": 0,
           "truncated": 0, "terminations": Counter(), "errors": Counter(), "tasks": Counter(), "profiles": Counter()}
    rng = np.random.default_rng(seed)
    env = None
    t0 = time.perf_counter()
    while res["steps"] < cell["steps"]:
        try:
            if env is None:
                env = MEPaMHapticEnv(**kwargs)
            obs, info = env.reset(seed=int(rng.integers(2**31)))
            res["episodes"] += 1
            res["tasks"][info["task"]] += 1
            res["profiles"][info["profile"]] += 1
            res["nan_obs"] += _nonfinite(obs)
            done = False
            while not done and res["steps"] < cell["steps"]:
                obs, r, term, trunc, info = env.step(rng.uniform(-1.0, 1.0, 6).astype(np.float32))
                res["steps"] += 1
                res["nan_obs"] += _nonfinite(obs)
                res["nan_reward"] += 0 if math.isfinite(r) else 1
                res["nan_info"] += sum(_nonfinite(info[k]) for k in ("wrench_felt", "wrench_ideal", "wrench_desired",
                                                                     "torques", "estimation_error_m"))
                done = term or trunc
                if term:
                    for reason in (info["termination"] or "unknown").split(","):
                        res["terminations"][reason] += 1
                elif trunc:
                    res["truncated"] += 1
        except Exception as exc:  # noqa: BLE001 - counting them is the point
            res["exceptions"] += 1
            res["steps"] += 1  # never loop forever on an env that fails at once
            res["errors"][f"{type(exc).__name__}: {exc}"[:160]] += 1
            if res["exceptions"] == 1:
                res["first_traceback"] = traceback.format_exc()
            if env is not None:
                env.close()
            env = None
    if env is not None:
        env.close()
    res["wall_s"] = time.perf_counter() - t0
    return res


SPEED_HEADERS = ("configuration", "steps/s", "real-time factor", "steps x repeats")
SWEEP_HEADERS = ("obs", "action", "source", "steps", "episodes", "NaN obs", "NaN reward", "NaN info",
                 "exceptions", "truncated", "terminations", "steps/s")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=results_dir("env"), help=results_help("env"))
    parser.add_argument("--quick", action="store_true", help="short timing loops and a 2,700-step sweep")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--sweep-steps", type=int, default=None,
                        help="random-action steps of the robustness sweep (default 100,000; --quick 2,700)")
    parser.add_argument("--speed-steps", type=int, default=None,
                        help="timed steps per repeat of the reference pair (default 20,000; --quick 2,000)")
    parser.add_argument("--skip-speed", action="store_true", help="only the robustness sweep")
    parser.add_argument("--skip-sweep", action="store_true", help="only the speed table")


def _speed_report(speed: list[dict]) -> tuple[str, list[str]]:
    rows = [[s["config"], f"{s['steps_per_s']:,.0f}",
             "" if math.isnan(s["real_time_factor"]) else f"{s['real_time_factor']:.3f}",
             f"{s['steps_per_repeat']:,} x {s['repeats']}"] for s in speed]
    mep, ref = speed[0]["steps_per_s"], speed[1]["steps_per_s"]
    ratio = mep / ref
    lines = [f"- MEPaM (reference config) {mep:,.0f} steps/s vs {REFERENCE_ID} {ref:,.0f} steps/s: "
             f"ratio {ratio:.3f} (target >= {TARGET_RATIO}: {'met' if ratio >= TARGET_RATIO else 'NOT met'})",
             f"- MEPaM steps/s target >= {TARGET_STEPS_PER_S:,.0f}: "
             f"{'met' if mep >= TARGET_STEPS_PER_S else 'NOT met'}; real-time factor {mep / CONTROL_HZ:.2f}"]
    if not has_image_extraction():
        lines.append("- pose_source vision_image skipped: mepam_env.vision.extraction is missing")
    return R.markdown_table(SPEED_HEADERS, rows), lines


def _sweep_report(sweep: list[dict]) -> tuple[str, list[str]]:
    rows = []
    total = Counter()
    for s in sweep:
        rows.append([s["obs_mode"], s["action_mode"], s["pose_source"], f"{s['steps']:,}", s["episodes"],
                     s["nan_obs"], s["nan_reward"], s["nan_info"], s["exceptions"], s["truncated"],
                     ", ".join(f"{k}: {v}" for k, v in sorted(s["terminations"].items())) or "-",
                     f"{s['steps'] / s['wall_s']:,.0f}"])
        total.update({k: s[k] for k in ("steps", "episodes", "nan_obs", "nan_reward", "nan_info", "exceptions",
                                        "truncated")})
        total.update({f"term:{k}": v for k, v in s["terminations"].items()})
    terms = {k[5:]: v for k, v in total.items() if k.startswith("term:")}
    ok = total["nan_obs"] == total["nan_reward"] == total["exceptions"] == 0
    tasks = Counter()
    profiles = Counter()
    for s in sweep:
        tasks.update(s["tasks"])
        profiles.update(s["profiles"])
    lines = [f"- {total['steps']:,} steps, {total['episodes']:,} episodes: NaN in observations {total['nan_obs']}, "
             f"rewards {total['nan_reward']}, info wrenches {total['nan_info']}; uncaught exceptions "
             f"{total['exceptions']} ({'OK' if ok else 'FAILED'})",
             f"- episode ends: truncated {total['truncated']}, terminated by reason "
             + (", ".join(f"{k}: {v}" for k, v in sorted(terms.items())) or "none"),
             "- episodes per task: " + ", ".join(f"{k} {v}" for k, v in sorted(tasks.items())),
             "- episodes per profile: " + ", ".join(f"{k} {v}" for k, v in sorted(profiles.items()))]
    for s in sweep:
        for msg, n in s["errors"].items():
            lines.append(f"  - {s['obs_mode']}/{s['action_mode']}/{s['pose_source']}: {n} x {msg}")
    return R.markdown_table(SWEEP_HEADERS, rows, align="lll" + "r" * 7 + "lr"), lines


def run(args: argparse.Namespace) -> int:
    total = R.Stopwatch()
    out = R.ensure_dir(args.out)
    print(R.cpu_summary())
    summary: dict = {"cpu": R.cpu_info(), "quick": bool(args.quick), "seed": args.seed}
    failed = False
    if not args.skip_speed:
        speed = measure_speed(speed_configs(args.quick, args.speed_steps), args.seed)
        table, lines = _speed_report(speed)
        print("\n## Steps per second (random actions, reset on episode end, best of repeats)\n")
        print(table)
        print("\n" + "\n".join(lines))
        R.write_text(out / "speed.md", R.cpu_summary() + "\n\n" + table + "\n\n" + "\n".join(lines))
        R.write_csv(out / "speed.csv", ("config", "steps_per_s", "real_time_factor", "steps", "repeats"),
                    [[s["config"], s["steps_per_s"], s["real_time_factor"], s["steps_per_repeat"], s["repeats"]]
                     for s in speed])
        summary["speed"] = speed
        summary["ratio"] = speed[0]["steps_per_s"] / speed[1]["steps_per_s"]
    if not args.skip_sweep:
        n = args.sweep_steps if args.sweep_steps is not None else (2_700 if args.quick else 100_000)
        cells = sweep_cells(n)
        sweep = [{**c, **run_sweep_cell(c, args.seed + k)} for k, c in enumerate(R.progress(cells, "sweep"))]
        table, lines = _sweep_report(sweep)
        print(f"\n## Robustness sweep (random actions; tasks: all virtual envs, profiles: all)\n")
        print(table)
        print("\n" + "\n".join(lines))
        R.write_text(out / "sweep.md", table + "\n\n" + "\n".join(lines))
        summary["sweep"] = [{k: (dict(v) if isinstance(v, Counter) else v) for k, v in s.items()} for s in sweep]
        failed = any(s["nan_obs"] or s["nan_reward"] or s["exceptions"] for s in sweep)
        for s in sweep:
            if "first_traceback" in s:
                print(f"\nfirst traceback ({s['obs_mode']}/{s['action_mode']}/{s['pose_source']}):\n"
                      f"{s['first_traceback']}")
    summary["runtime_s"] = total.elapsed_s
    R.write_text(out / "summary.json", json.dumps(summary, indent=2, default=float))
    print(f"\nwrote {out}/speed.{{md,csv}}, sweep.md, summary.json; total run time {total.elapsed_s:.1f} s")
    return 1 if failed else 0
