"""``env`` mode: simulation speed of MEPaM-Haptic vs Gymnasium's Reacher-v5, and a robustness sweep.

Speed: every configuration is built with ``gymnasium.make(id, disable_env_checker=True, **kwargs)``
(so both environments carry the same wrappers: the registered ``TimeLimit`` and ``OrderEnforcing``),
reset with a seed, warmed up, then timed over ``n`` steps of ``action_space.sample()`` with a reset
whenever an episode ends (the reset is inside the timed loop). Each MEPaM configuration is timed
*interleaved* with one Reacher-v5 instance in the same process, in CPU time of the thread
(``time.thread_time``): a repeat's ``n`` steps of each run alternate in blocks of ``block`` steps
(default 250, about 40 ms), so that machine load and frequency changes, which on a shared VM move
either run by up to 2x within a second, hit both alike; the figure of merit is the median over the
repeats of the per-repeat ratio (MEPaM steps per CPU second / Reacher's, each summed over its
blocks). Steps per CPU second are the medians of the repeats. (Until session 17 each repeat timed
its ``n`` steps in one block per env; per-repeat ratios then spread over 0.46-1.02 on this VM.) The
real-time factor is steps/s divided by the control rate (1 kHz: 1 step = 1 ms simulated).
Reproduce with the command printed at the top of the table (``python -m agents.benchmark env
--skip-sweep``).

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
import statistics
import time
import traceback
from collections import Counter
from pathlib import Path

import numpy as np

import mepam_env  # noqa: F401  (registers MEPaM-Haptic-v0/v1 for gym.make)
from mepam_env.env import MEPaMHapticEnv
from mepam_env.haptics import DEFAULT_CONTROL_DT_S, list_profiles, list_virtual_envs

from ..paths import results_dir, results_help
from ..runs import make_env
from . import report as R
from .optional import has_image_extraction

TARGET_STEPS_PER_S = 10_000.0
TARGET_RATIO = 0.7
"""Issue #15: the default configuration at >= 0.7x Reacher-v5's steps per CPU second."""
MEPAM_ID = mepam_env.ENV_ID
REFERENCE_ID = "Reacher-v5"
CONTROL_HZ = 1.0 / DEFAULT_CONTROL_DT_S
"""The env's default control rate (1 kHz: 1 step = 1 ms simulated)."""
DEFAULT_STEPS, DEFAULT_REPEATS = 3_000, 4
QUICK_STEPS, QUICK_REPEATS = 1_000, 2


def speed_configs(quick: bool, steps: int | None = None, repeats: int | None = None) -> list[dict]:
    """(label, kwargs, steps per repeat, repeats) of the MEPaM rows; the first is the reference
    configuration (the registered default id with the env's defaults: plucker observations,
    vision pose source with the paper noise, full info).

    ``steps``: steps per repeat of the first three rows (default 3,000; quick 1,000); the slow rows
    scale down from it. ``repeats``: repeats of every row (default 4; quick 2).
    """
    n = steps or (QUICK_STEPS if quick else DEFAULT_STEPS)
    r = repeats or (QUICK_REPEATS if quick else DEFAULT_REPEATS)
    cfg = [
        ("v2 default: plucker / vision (paper)", {}, n, r),
        ("state obs / vision (paper)", {"obs_mode": "state"}, n, r),
        ("plucker / oracle", {"pose_source": "oracle"}, n, r),
        ("plucker / encoder", {"pose_source": "encoder"}, max(1, n // 2), r),
        ("plucker / vision_fused", {"pose_source": "vision_fused"}, max(1, n // 2), r),
        ("info_mode=scalars / vision (paper)", {"info_mode": "scalars"}, max(1, n // 2), r),
        ("plucker / vision (gaussian 1 px)", {"noise": ("gaussian", 1.0)}, max(1, n // 4), r),
        ("image 96x72 / vision (paper)", {"obs_mode": "image"}, max(1, n // 10), r),
    ]
    if has_image_extraction():
        cfg.append(("plucker / vision_image 640x480", {"pose_source": "vision_image"}, max(20, n // 40), r))
    return [dict(label=a, id=MEPAM_ID, kwargs=b, steps=c, repeats=d) for a, b, c, d in cfg]


class SpeedRun:
    """One environment, warmed up, timed block by block in CPU time (:meth:`cpu_s`)."""

    def __init__(self, env_id: str, kwargs: dict, seed: int = 0, warmup: int = 200) -> None:
        self.env = make_env(env_id, disable_env_checker=True, **kwargs)
        self.env.reset(seed=seed)
        self.env.action_space.seed(seed)
        self.resets = 0
        self._loop(warmup)

    def _loop(self, n: int) -> None:
        env, sample = self.env, self.env.action_space.sample
        for _ in range(n):
            _, _, term, trunc, _ = env.step(sample())
            if term or trunc:
                env.reset()
                self.resets += 1

    def cpu_s(self, n: int) -> float:
        """CPU seconds of the thread over ``n`` steps."""
        t0 = time.thread_time()
        self._loop(n)
        return time.thread_time() - t0

    def close(self) -> None:
        self.env.close()


def interleaved_steps_per_s(run: SpeedRun, ref: SpeedRun, n: int, block: int) -> tuple[float, float]:
    """(steps per CPU second of ``run``, of ``ref``) over ``n`` steps each, alternating in blocks of
    ``block`` steps (the last block shorter)."""
    t_run = t_ref = 0.0
    done = 0
    while done < n:
        k = min(block, n - done)
        t_run += run.cpu_s(k)
        t_ref += ref.cpu_s(k)
        done += k
    return n / max(t_run, 1e-9), n / max(t_ref, 1e-9)


DEFAULT_BLOCK = 250
"""Steps per alternation of the interleaved timing (see the module docstring)."""


def measure_speed(configs: list[dict], seed: int = 0, block: int = DEFAULT_BLOCK) -> list[dict]:
    """Per MEPaM configuration: repeats interleaved with one Reacher-v5 run (same number of steps,
    alternating every ``block`` steps), steps per CPU second of both and the per-repeat ratios (see
    the module docstring)."""
    if isinstance(block, bool) or int(block) != block or block < 1:
        raise ValueError(f"block must be an integer >= 1 (steps per alternation), got {block!r}")
    out = []
    ref = SpeedRun(REFERENCE_ID, {}, seed)
    for c in R.progress(configs, "env speed"):
        run = SpeedRun(c["id"], c["kwargs"], seed, warmup=max(1, min(200, c["steps"] // 4)))
        mep, rea = [], []
        for _ in range(c["repeats"]):
            a, b = interleaved_steps_per_s(run, ref, c["steps"], int(block))
            mep.append(a)
            rea.append(b)
        run.close()
        ratios = [a / b for a, b in zip(mep, rea)]
        sps = statistics.median(mep)
        out.append({"config": c["label"], "kwargs": repr(c["kwargs"]), "steps_per_s": sps,
                    "reference_steps_per_s": statistics.median(rea), "ratio": statistics.median(ratios),
                    "ratio_min": min(ratios), "ratio_max": max(ratios), "real_time_factor": sps / CONTROL_HZ,
                    "steps_per_repeat": c["steps"], "repeats": c["repeats"], "block": int(block)})
    ref.close()
    return out


# ---- where a step's time goes ----------------------------------------------------------

PROFILED_CALLS = (  # (object path on the unwrapped env, method): the public callees of env.step
    ("sim", "step_clipped"), ("scenario", "apply"), ("source", "update"), ("controller", "render"),
    ("controller", "begin"), ("controller", "torques"), ("physics", "step_state"), ("physics", "platform_pose"),
    ("physics", "diverged"), ("source", "pose"), ("user_port", "sample_physics"),
)
"""(``controller.render`` is the compiled control step of the default path; ``begin`` and
``torques`` run on the Python path: passivity control or a user's ``VirtualEnv``;
``user_port.sample_physics`` includes ``physics.user_port_sample``.)"""


def profile_step(kwargs: dict, steps: int, seed: int = 0) -> list[dict]:
    """CPU time (``time.thread_time``) per step of each public callee of ``env.step`` and of the rest
    (the step's own lines, its kernels, info, the wrappers), by wrapping the callees on one env
    (each wrapper adds about 1 us to its row); ``action_space.sample`` is timed apart."""
    run = SpeedRun(MEPAM_ID, kwargs, seed)
    u = run.env.unwrapped
    acc = Counter()
    tt = time.thread_time

    def wrap(obj, name: str, label: str) -> None:
        f = getattr(obj, name)

        def timed(*a, **k):
            t0 = tt()
            r = f(*a, **k)
            acc[label] += tt() - t0
            return r

        setattr(obj, name, timed)

    for owner, name in PROFILED_CALLS:
        wrap(getattr(u, owner), name, f"{owner}.{name}")
    env, sample = run.env, run.env.action_space.sample
    t_sample = t_step = 0.0
    for _ in range(steps):
        t0 = tt()
        a = sample()
        t1 = tt()
        _, _, term, trunc, _ = env.step(a)
        t_step += tt() - t1
        t_sample += t1 - t0
        if term or trunc:
            env.reset()
    run.close()
    rows = [{"part": k, "us_per_step": v / steps * 1e6, "share": v / t_step} for k, v in acc.most_common()]
    rest = t_step - sum(acc.values())
    rows.append({"part": "rest: env.step's own lines, its kernels, info, wrappers", "us_per_step": rest / steps * 1e6,
                 "share": rest / t_step})
    rows.append({"part": "(action_space.sample, not in the shares)", "us_per_step": t_sample / steps * 1e6,
                 "share": float("nan")})
    return rows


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


SPEED_HEADERS = ("configuration", "steps/CPU-s", f"{REFERENCE_ID} steps/CPU-s", "ratio (median)",
                 "ratio min-max", "real-time factor", "steps x repeats")
SWEEP_HEADERS = ("obs", "action", "source", "steps", "episodes", "NaN obs", "NaN reward", "NaN info",
                 "exceptions", "truncated", "terminations", "steps/s")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=results_dir("env"), help=results_help("env"))
    parser.add_argument("--quick", action="store_true", help="short timing loops and a 2,700-step sweep")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--sweep-steps", type=int, default=None,
                        help="random-action steps of the robustness sweep (default 100,000; --quick 2,700)")
    parser.add_argument("--speed-steps", type=int, default=None,
                        help="timed steps per repeat of the first rows (default 3,000; --quick 1,000)")
    parser.add_argument("--speed-repeats", type=int, default=None,
                        help="interleaved repeats per row (default 4; --quick 2)")
    parser.add_argument("--speed-block", type=int, default=DEFAULT_BLOCK,
                        help="steps per alternation between MEPaM and Reacher-v5 within a repeat")
    parser.add_argument("--speed-rows", type=int, default=None,
                        help="time only the first N rows (1: the reference configuration; 3: + state obs, oracle)")
    parser.add_argument("--profile-steps", type=int, default=0,
                        help="also print where a step of the reference configuration spends its CPU time (N steps)")
    parser.add_argument("--skip-speed", action="store_true", help="only the robustness sweep")
    parser.add_argument("--skip-sweep", action="store_true", help="only the speed table")
    parser.add_argument("--skip-speed-table", action="store_true", help="no speed table (e.g. only --profile-steps)")


def speed_command(args: argparse.Namespace) -> str:
    """The command line that reproduces the speed table."""
    cmd = "python -m agents.benchmark env --skip-sweep"
    if args.quick:
        cmd += " --quick"
    if args.speed_steps:
        cmd += f" --speed-steps {args.speed_steps}"
    if args.speed_repeats:
        cmd += f" --speed-repeats {args.speed_repeats}"
    if args.speed_rows:
        cmd += f" --speed-rows {args.speed_rows}"
    if args.speed_block != DEFAULT_BLOCK:
        cmd += f" --speed-block {args.speed_block}"
    if args.seed:
        cmd += f" --seed {args.seed}"
    return cmd


def _speed_report(speed: list[dict]) -> tuple[str, list[str]]:
    rows = [[s["config"], f"{s['steps_per_s']:,.0f}", f"{s['reference_steps_per_s']:,.0f}", f"{s['ratio']:.3f}",
             f"{s['ratio_min']:.3f}-{s['ratio_max']:.3f}", f"{s['real_time_factor']:.2f}",
             f"{s['steps_per_repeat']:,} x {s['repeats']}"] for s in speed]
    head = speed[0]
    ratio = head["ratio"]
    lines = [f"- {MEPAM_ID} (reference config: {head['config']}) {head['steps_per_s']:,.0f} steps/CPU-s vs "
             f"{REFERENCE_ID} {head['reference_steps_per_s']:,.0f}: ratio {ratio:.3f} (median of "
             f"{head['repeats']} interleaved repeats; target >= {TARGET_RATIO}: "
             f"{'met' if ratio >= TARGET_RATIO else 'NOT met'})",
             f"- steps/CPU-s target >= {TARGET_STEPS_PER_S:,.0f}: "
             f"{'met' if head['steps_per_s'] >= TARGET_STEPS_PER_S else 'NOT met'}; real-time factor "
             f"{head['real_time_factor']:.2f}"]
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
    if not args.skip_speed and not args.skip_speed_table:
        configs = speed_configs(args.quick, args.speed_steps, args.speed_repeats)
        speed = measure_speed(configs[:args.speed_rows] if args.speed_rows else configs, args.seed, args.speed_block)
        table, lines = _speed_report(speed)
        cmd = speed_command(args)
        print("\n## Steps per CPU second (random actions, reset on episode end, each row interleaved with "
              f"{REFERENCE_ID})\n\n`{cmd}`\n")
        print(table)
        print("\n" + "\n".join(lines))
        R.write_text(out / "speed.md", R.cpu_summary() + f"\n\n`{cmd}`\n\n" + table + "\n\n" + "\n".join(lines))
        keys = ("config", "kwargs", "steps_per_s", "reference_steps_per_s", "ratio", "ratio_min", "ratio_max",
                "real_time_factor", "steps_per_repeat", "repeats", "block")
        R.write_csv(out / "speed.csv", keys, [[s[k] for k in keys] for s in speed])
        summary["speed"] = speed
        summary["ratio"] = speed[0]["ratio"]
        summary["speed_command"] = cmd
    if args.profile_steps:
        prof = profile_step({}, args.profile_steps, args.seed)
        table = R.markdown_table(("part of env.step", "CPU us/step", "share"),
                                 [[r["part"], f"{r['us_per_step']:.1f}",
                                   "" if math.isnan(r["share"]) else f"{100 * r['share']:.1f} %"] for r in prof])
        print(f"\n## CPU time per step of {MEPAM_ID} (defaults), by callee of env.step "
              f"({args.profile_steps:,} steps)\n\n`python -m agents.benchmark env --skip-sweep --skip-speed-table "
              f"--profile-steps {args.profile_steps}`\n")
        print(table)
        R.write_text(out / "step_profile.md", table)
        summary["step_profile"] = prof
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
    written = [n for n in ("speed.md", "speed.csv", "step_profile.md", "sweep.md", "summary.json") if (out / n).exists()]
    print(f"\nwrote {out}/ {', '.join(written)}; total run time {total.elapsed_s:.1f} s")
    return 1 if failed else 0
