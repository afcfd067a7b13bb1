"""Evaluate a trained run (or a baseline) on MEPaM-Haptic-v0, per user profile.

    python -m agents.evaluate RUN_DIR [--episodes N] [--profile P ...] [--pose-source S]
                              [--deterministic | --stochastic] [--model final|best|PATH]
                              [--compare NAME] [--video out.mp4] [--json out.json]
    python -m agents.evaluate --baseline NAME [--config configs/x.yaml] ...
    python -m agents.evaluate RUN_SEED0 RUN_SEED1 RUN_SEED2 --compare zero   # + ratio mean ± std over runs

The env kwargs are those of the run's ``config.yaml`` (a baseline: ``--config``'s, else the env
defaults), then ``--pose-source`` (default: the run's own, so a run trained on ``vision_predicted`` is
evaluated on it), ``--noise``, ``--episode-length-s`` (default 2.0 s, the env's
standard episode, whatever the training length) and ``--env-kwarg key=value``; each profile
replaces ``profile``. Episode ``k`` of every profile uses seed ``--seed + k``, so runs and
baselines see the same episodes. The VecNormalize statistics are frozen and rewards are not
normalised (the return is the env's reward). Printed: one Markdown table, one row per profile
plus ``all`` (RMSE pooled over all steps of all profiles), with ``--compare B`` also the ratio of
force RMSE to baseline ``B`` on the same episodes.

A baseline ``NAME`` (``--baseline``, ``--compare``) is one of :data:`agents.baselines.BASELINES` (zero,
handwritten, random) or a hand-written controller of :data:`agents.baselines.HAND_WRITTEN_CONTROLLERS`
(also tdpc, tdpc+handwritten): its residual agent on the run's (or ``--config``'s) env kwargs plus the
controller's own (``passivity_control="tdpc"``). So ``--compare tdpc`` puts the passivity controller
under the zero residual, and ``--compare zero`` is the zero residual on the run's env kwargs as they are
(for a run trained with ``passivity_control: tdpc`` that is the tdpc controller too).

A run trained with a ``base_controller`` (:mod:`agents.stacking`) is evaluated on the env it trained on:
its policy's residual stacked on that controller's. A baseline always drives the plain env, so
``--compare tdpc+handwritten`` on a run stacked on ``tdpc+handwritten`` compares it with its base alone.
"""

from __future__ import annotations

import argparse
import copy
import importlib.util
import json
import math
import os
import sys
from pathlib import Path
from typing import Any, Sequence

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

import mepam_env  # noqa: E402
from mepam_env.env import HELD_OUT_PROFILES  # noqa: E402

from .baselines import BASELINES, HAND_WRITTEN_CONTROLLERS, make_controller  # noqa: E402
from .config import ConfigError, load_config, parse_override, validate_env_kwargs  # noqa: E402
from .cli import USER_ERRORS, check_env_kwargs, fail  # noqa: E402
from .metrics import METRIC_KEYS, EpisodeResult, NormalizedAgent, run_episode, run_episodes, summarize  # noqa: E402
from .paths import prog  # noqa: E402
from .runs import load_run, make_single_env  # noqa: E402

EVAL_EPISODE_LENGTH_S = 2.0


def held_out_profiles() -> tuple[str, ...]:
    return tuple(HELD_OUT_PROFILES)


BASELINE_NAMES = tuple(BASELINES) + tuple(n for n in HAND_WRITTEN_CONTROLLERS if n not in BASELINES)
"""Names ``--baseline`` and ``--compare`` take: the residual baselines, then the other hand-written controllers."""


def check_baseline_name(name: str, parameter: str = "baseline") -> str:
    """``name`` if it is one of :data:`BASELINE_NAMES`, else a ValueError naming ``parameter`` and the names."""
    if name not in BASELINE_NAMES:
        raise ValueError(f"{parameter} must be one of {', '.join(BASELINE_NAMES)}; got {name!r}")
    return name


def baseline_env_kwargs(name: str, env_kwargs: dict | None = None) -> dict:
    """``env_kwargs`` (a copy) plus the env kwargs baseline ``name`` needs (those of its
    :data:`HAND_WRITTEN_CONTROLLERS` entry; none for ``random``)."""
    check_baseline_name(name)
    kw = copy.deepcopy(env_kwargs or {})
    if name in HAND_WRITTEN_CONTROLLERS:
        kw.update(copy.deepcopy(HAND_WRITTEN_CONTROLLERS[name][1]))
    return kw


def make_baseline(name: str, env, seed: int = 0):
    """A baseline of :data:`BASELINE_NAMES` built with the env's action scales and rate (a hand-written
    controller's residual agent: :func:`agents.baselines.make_controller`; build ``env`` with
    :func:`baseline_env_kwargs`)."""
    check_baseline_name(name)
    if name not in BASELINES:
        return make_controller(name, env)
    cls = BASELINES[name]
    u = env.unwrapped
    if name == "random":
        return cls(env.action_space, seed=seed)
    if name == "handwritten":
        kw = getattr(u, "init_kwargs", {})
        return cls(env.action_space, residual_force_n=kw.get("residual_force_n", 2.0),
                   residual_moment_nm=kw.get("residual_moment_nm", 0.1), control_dt_s=u.dt)
    return cls(env.action_space)


def load_agent_run(run_dir: str | Path, which: str = "final"):
    """``(model, VecNormalize or None, config)`` of a run directory: :func:`agents.runs.load_run` for an SB3
    run, :func:`agents.rllib.checkpoint.load_rllib_run` for an RLlib one (it has ``rllib.yaml``; ray is
    imported only then)."""
    from .rllib.checkpoint import is_rllib_run, load_rllib_run

    if is_rllib_run(run_dir):
        return load_rllib_run(run_dir, which)
    return load_run(run_dir, which)


class AgentSpec:
    """What to evaluate: a run directory or a baseline name, and the env kwargs it uses."""

    def __init__(self, run_dir: str | Path | None = None, baseline: str | None = None, which: str = "final",
                 config: str | Path | None = None) -> None:
        if (run_dir is None) == (baseline is None):
            raise ValueError("give exactly one of run_dir and baseline")
        self.run_dir, self.baseline, self.which = run_dir, baseline, which
        self.model = self.vecnorm = None
        self.base_controller: str | None = None  # a run's config key: its envs are StackedResidual
        if run_dir is not None:
            self.model, self.vecnorm, cfg = load_agent_run(run_dir, which)
            self.env_kwargs = copy.deepcopy(cfg.env_kwargs)  # with the base controller's, if any (merged)
            self.env_id = cfg.env_id
            self.base_controller = getattr(cfg, "base_controller", None)
            self.label = f"{Path(run_dir).name} ({which})"
        else:
            check_baseline_name(baseline)
            self.env_kwargs, self.env_id = {}, mepam_env.ENV_ID
            if config is not None:
                cfg = load_config(config)
                self.env_kwargs, self.env_id = copy.deepcopy(cfg.env_kwargs), cfg.env_id
            self.env_kwargs = baseline_env_kwargs(baseline, self.env_kwargs)
            self.label = f"baseline {baseline}"

    @classmethod
    def compare(cls, name: str, spec: "AgentSpec") -> "AgentSpec":
        """Baseline ``name`` on ``spec``'s env (its env id and kwargs plus the baseline's own)."""
        out = cls(baseline=name)
        out.env_kwargs, out.env_id = baseline_env_kwargs(name, spec.env_kwargs), spec.env_id
        return out

    def agent(self, env, seed: int = 0):
        if self.baseline is not None:
            return make_baseline(self.baseline, env, seed)
        return NormalizedAgent(self.model, self.vecnorm)


def eval_env_kwargs(base: dict, profile: str | None = None, pose_source: str | None = None, noise: Any = None,
                    episode_length_s: float | None = EVAL_EPISODE_LENGTH_S, extra: dict | None = None) -> dict:
    kw = copy.deepcopy(base)
    kw.pop("render_mode", None)
    for k, v in (("profile", profile), ("pose_source", pose_source), ("noise", noise),
                 ("episode_length_s", episode_length_s)):
        if v is not None:
            kw[k] = v
    kw.update(extra or {})
    return kw


def evaluate(spec: AgentSpec, profiles: Sequence[str] | None = None, episodes: int = 5, seed: int = 1000,
             pose_source: str | None = None, noise: Any = None,
             episode_length_s: float | None = EVAL_EPISODE_LENGTH_S, deterministic: bool = True,
             env_kwargs: dict | None = None, progress: bool = False) -> dict[str, list[EpisodeResult]]:
    """Episodes per profile: ``{profile: [EpisodeResult, ...]}`` (profiles default: held-out set;
    ``pose_source`` / ``noise`` None: the run's own, as the CLI's defaults)."""
    profiles = list(profiles) if profiles else list(held_out_profiles())
    out: dict[str, list[EpisodeResult]] = {}
    for p in profiles:
        kw = eval_env_kwargs(spec.env_kwargs, p, pose_source, noise, episode_length_s, env_kwargs)
        env = make_single_env(spec.env_id, kw, monitor=False, base_controller=spec.base_controller)
        try:
            out[p] = run_episodes(env, spec.agent(env, seed), episodes, seed=seed, deterministic=deterministic)
        finally:
            env.close()
        if progress:
            s = summarize(out[p])
            print(f"  {spec.label}: {p}: force RMSE {s['force_rmse_n']:.3f} N", file=sys.stderr)
    return out


def summarize_profiles(results: dict[str, list[EpisodeResult]]) -> dict[str, dict]:
    """``{profile: summarize(...)}`` plus ``all`` (every episode of every profile)."""
    out = {p: summarize(r) for p, r in results.items()}
    out["all"] = summarize([e for r in results.values() for e in r])
    return out


_COLUMNS = (("force_rmse_n", "force RMSE (N)", "{:.3f}"), ("moment_rmse_nm", "moment RMSE (N m)", "{:.4f}"),
            ("return_mean", "return", "{:.1f}"), ("length_mean", "length", "{:.0f}"),
            ("est_err_mm", "est. err (mm)", "{:.3f}"), ("est_err_deg", "est. err (deg)", "{:.3f}"),
            ("saturation", "saturation (%)", "{:.2f}"), ("terminated_frac", "terminated", "{:.2f}"))


def markdown_table(summaries: dict[str, dict], compare: dict[str, dict] | None = None,
                   compare_name: str = "baseline") -> str:
    """Markdown table of :func:`summarize_profiles` output (optionally with ratios to ``compare``)."""
    head = ["profile", "episodes"] + [c[1] for c in _COLUMNS]
    if compare:
        head += [f"force RMSE / {compare_name}", f"moment RMSE / {compare_name}"]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join(["---"] + ["---:"] * (len(head) - 1)) + "|"]
    for p, s in summaries.items():
        row = [p, str(s["n_episodes"])]
        for key, _, fmt in _COLUMNS:
            v = s[key] * (100.0 if key == "saturation" else 1.0)
            row.append(fmt.format(v))
        if compare:
            c = compare.get(p)
            for key in ("force_rmse_n", "moment_rmse_nm"):
                row.append(f"{s[key] / c[key]:.3f}" if c and c[key] > 0 else "n/a")
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def record_video(spec: AgentSpec, path: str | Path, profile: str, seed: int, pose_source: str | None = None,
                 episode_length_s: float | None = EVAL_EPISODE_LENGTH_S, env_kwargs: dict | None = None,
                 deterministic: bool = True, fps: int = 50, size: tuple[int, int] = (480, 360)) -> Path:
    """MP4 of one episode: outside view | leg camera, side by side, subsampled to ~``fps`` (``pose_source``
    None: the run's own)."""
    kw = eval_env_kwargs(spec.env_kwargs, profile, pose_source, None, episode_length_s, env_kwargs)
    kw.update(render_mode="rgb_array", render_size=tuple(size))
    env = make_single_env(spec.env_id, kw, monitor=False, base_controller=spec.base_controller)
    control_hz = 1.0 / env.unwrapped.dt
    every = max(1, int(round(control_hz / fps)))
    frames: list[np.ndarray] = []

    def grab(e, t):
        if t % every == 0:
            outside = e.render()
            leg = e.unwrapped.render(camera="leg_camera")
            if leg.shape[0] != outside.shape[0]:
                leg = cv2.resize(leg, (int(leg.shape[1] * outside.shape[0] / leg.shape[0]), outside.shape[0]))
            frames.append(np.concatenate([outside, leg], axis=1))

    try:
        run_episode(env, spec.agent(env, seed), seed, deterministic, frame_fn=grab)
    finally:
        env.close()
    real_fps = control_hz / every
    write_mp4(path, frames, real_fps)
    return Path(path)


def write_mp4(path: str | Path, frames: Sequence[np.ndarray], fps: float) -> None:
    """H.264 MP4 (yuv420p) through imageio-ffmpeg (a dependency); a clear RuntimeError if it is missing."""
    path = Path(path)
    if importlib.util.find_spec("imageio_ffmpeg") is None:
        raise RuntimeError(f"cannot write {path}: the H.264 writer needs imageio-ffmpeg, a dependency of "
                           "mepam-haptic (pip install imageio-ffmpeg)")
    import imageio.v2 as imageio  # lazy: only for --video

    path.parent.mkdir(parents=True, exist_ok=True)
    with imageio.get_writer(str(path), format="FFMPEG", fps=fps, codec="libx264", pixelformat="yuv420p",
                            macro_block_size=8) as w:
        for f in frames:
            w.append_data(np.ascontiguousarray(f))


def _jsonable(summaries: dict) -> dict:
    return {p: {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in s.items()}
            for p, s in summaries.items()}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=prog("mepam-evaluate", "agents.evaluate"),
                                description=__doc__.split("\n\n")[0])
    p.add_argument("run_dir", nargs="*", help="run directory written by agents.train (several: one table each, "
                   "and with --compare a table of ratios over the runs, e.g. seeds)")
    p.add_argument("--baseline", help=f"evaluate a baseline instead: {' | '.join(BASELINE_NAMES)}")
    p.add_argument("--config",
                   help="with --baseline: take the env kwargs from this run config (a path or a shipped name)")
    p.add_argument("--model", default="final", help="final (model.zip), best (best_model.zip) or a .zip path")
    p.add_argument("--episodes", "-n", type=int, default=5, help="episodes per profile (default 5)")
    p.add_argument("--profile", "-p", nargs="+", action="extend", help="profiles (default: the held-out set)")
    p.add_argument("--pose-source", default=None,
                   help="pose source (default: the run's, or --config's; else the env default, vision)")
    p.add_argument("--noise", help="noise model of vision (YAML value, e.g. paper, none, [gaussian, 1.0])")
    p.add_argument("--episode-length-s", type=float, default=EVAL_EPISODE_LENGTH_S,
                   help=f"episode length (default {EVAL_EPISODE_LENGTH_S} s)")
    p.add_argument("--env-kwarg", action="append", default=[], metavar="KEY=VALUE", help="extra env kwarg (YAML value)")
    p.add_argument("--seed", type=int, default=1000, help="seed of the first episode (default 1000)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--deterministic", dest="deterministic", action="store_true", default=True,
                   help="mean action (default)")
    g.add_argument("--stochastic", dest="deterministic", action="store_false", help="sample actions")
    p.add_argument("--compare", help="also run this baseline on the same episodes and print RMSE ratios "
                   f"({' | '.join(BASELINE_NAMES)}; a controller's env kwargs are added to the run's)")
    p.add_argument("--video", metavar="PATH.mp4",
                   help="write an H.264 MP4 (imageio-ffmpeg) of the first profile's first episode to this path")
    p.add_argument("--json", help="write the summaries as JSON")
    return p


def ratio_table(per_run: dict[str, dict], cmp_by_run: dict[str, dict], compare_name: str,
                key: str = "force_rmse_n") -> str:
    """One row per run: ``key`` / baseline per profile, then mean ± std (population) and mean ± standard
    error (sample std / sqrt(runs)) over the runs."""
    profiles = list(next(iter(per_run.values())).keys())
    head = ["run"] + profiles
    lines = [f"{key} / {compare_name}:", "", "| " + " | ".join(head) + " |",
             "|" + "|".join(["---"] + ["---:"] * len(profiles)) + "|"]
    ratios = {p: [] for p in profiles}
    for run, s in per_run.items():
        row = [run]
        for p in profiles:
            c = cmp_by_run[run][p][key]
            r = s[p][key] / c if c > 0 else float("nan")
            ratios[p].append(r)
            row.append(f"{r:.3f}")
        lines.append("| " + " | ".join(row) + " |")
    if len(per_run) > 1:
        lines.append("| mean ± std | " + " | ".join(
            f"{np.mean(v):.3f} ± {np.std(v):.3f}" for v in ratios.values()) + " |")
        lines.append("| mean ± SE | " + " | ".join(  # standard error of the mean: sample std / sqrt(runs)
            f"{np.mean(v):.3f} ± {np.std(v, ddof=1) / np.sqrt(len(v)):.3f}" for v in ratios.values()) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if bool(args.run_dir) == bool(args.baseline):
        print("error: give RUN_DIR(s) or --baseline NAME (not both)", file=sys.stderr)
        return 2
    try:
        extra = {}
        for item in args.env_kwarg:
            path, value = parse_override(item)
            extra[".".join(path)] = value
        validate_env_kwargs(extra, "--env-kwarg")
        noise = parse_override(f"noise={args.noise}")[1] if args.noise is not None else None
        if args.baseline is not None:
            check_baseline_name(args.baseline, "--baseline")
        if args.compare is not None:
            check_baseline_name(args.compare, "--compare")
        specs = ([AgentSpec(r, None, args.model) for r in args.run_dir] if args.run_dir
                 else [AgentSpec(None, args.baseline, args.model, args.config)])
        if args.episodes < 1:
            raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
        if not args.episode_length_s > 0:
            raise ValueError(f"--episode-length-s must be > 0, got {args.episode_length_s}")
        for spec in specs:  # build each env once (its checks name the argument), before any episode
            check_env_kwargs({**spec.env_kwargs, **extra,
                              **({"pose_source": args.pose_source} if args.pose_source is not None else {}),
                              **({"noise": noise} if noise is not None else {})}, spec.env_id)
    except (ConfigError, *USER_ERRORS) as e:
        return fail(e)
    common = dict(profiles=args.profile, episodes=args.episodes, seed=args.seed, pose_source=args.pose_source,
                  noise=noise, episode_length_s=args.episode_length_s, env_kwargs=extra)
    per_run, cmp_by_run, cmp_cache, out_json = {}, {}, {}, []
    for spec in specs:
        res = summarize_profiles(evaluate(spec, deterministic=args.deterministic, progress=True, **common))
        cmp = None
        if args.compare:
            ck = json.dumps([spec.env_id, spec.env_kwargs], sort_keys=True, default=str)
            if ck not in cmp_cache:  # the baseline on the same env kwargs and episode seeds, once
                cspec = AgentSpec.compare(args.compare, spec)
                cmp_cache[ck] = summarize_profiles(evaluate(cspec, progress=True, **common))
            cmp = cmp_cache[ck]
        pose = args.pose_source or spec.env_kwargs.get("pose_source", "vision")
        print(f"\n{spec.label}: pose_source={pose}, {args.episodes} episodes per profile, "
              f"seeds {args.seed}..{args.seed + args.episodes - 1}, "
              f"{'deterministic' if args.deterministic else 'stochastic'}\n")
        print(markdown_table(res, cmp, args.compare or "baseline"))
        per_run[spec.label], cmp_by_run[spec.label] = res, cmp
        out_json.append({"agent": spec.label, "summary": _jsonable(res), "compare": _jsonable(cmp) if cmp else None})
    if args.compare:
        for ck, cmp in cmp_cache.items():
            print(f"\nbaseline {args.compare}:\n")
            print(markdown_table(cmp))
        if len(specs) > 1:
            print()
            print(ratio_table(per_run, cmp_by_run, args.compare))
            print()
            print(ratio_table(per_run, cmp_by_run, args.compare, key="moment_rmse_nm"))
    if args.json:
        Path(args.json).write_text(json.dumps({"args": vars(args), "results": out_json}, indent=2, default=str))
    if args.video:
        prof = (args.profile or list(held_out_profiles()))[0]
        out = record_video(specs[0], args.video, prof, args.seed, args.pose_source, args.episode_length_s, extra,
                           args.deterministic)
        print(f"\nvideo: {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
