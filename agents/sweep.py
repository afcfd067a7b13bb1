"""Sweep env kwargs and hyperparameters x seeds with Ray Tune; each trial trains, then is evaluated on the
held-out profiles with :mod:`agents.evaluate`'s metrics.

    python -m agents.sweep SWEEP.yaml [--out DIR] [--address HOST:PORT] [--num-cpus N] [--set key=value ...]
    python -m agents.sweep --resume DIR          # continue an interrupted sweep (Tune's own restore)

(``mepam-sweep`` once installed with the ``[ray]`` extra.) The sweep file (example:
``agents/configs/sweeps/residual_gate.yml``: ``python -m agents.sweep residual_gate``)::

    name: residual_gate
    base: ppo_residual_plucker      # a run config (path or shipped name), as for agents.train
    backend: rllib                  # rllib (agents.rllib) or sb3 (agents.train), the same config either way
    set: {total_timesteps: 100000}  # overrides of every trial (dotted keys, as --set)
    grid:                           # dotted key -> values: Tune grid_search, the cartesian product
      env_kwargs.residual_gate: [contact, none]
    search: {}                      # dotted key -> {uniform: [lo, hi]} | {loguniform: [lo, hi]} | {choice: [...]}
    num_samples: 1                  # samples of `search` per grid point and seed
    seeds: [0, 1]
    eval: {episodes: 5, episode_length_s: 2.0, profiles: null, seed: 1000, compare: zero}
    resources: {cpus_per_trial: 1.0, max_concurrent: 2}

``resources.cpus_per_trial`` is the trial's main process; an RLlib trial also requests
``rllib.num_cpus_per_env_runner`` per env runner (fractions: two trials share the 2 CPUs of this machine
with 0.5 + 0.5 each). Outputs in ``DIR`` (default ``results/sweep/<name>``): Tune's experiment directory
(trials, checkpoints), ``results.csv`` and ``results.md`` (one row per trial: its parameters, seed, the
held-out force and moment RMSE, the zero residual's on the same episodes and the ratio; then the mean and
standard error over seeds per setting) and ``results.png``. An RLlib trial reports a checkpoint every
``checkpoint_every`` iterations, and a resumed sweep continues each unfinished trial from its last one
(an SB3 trial restarts from the beginning); finished trials are kept.
"""

from __future__ import annotations

import argparse
import copy
import csv
import math
import os
import sys
import tempfile
from dataclasses import dataclass, field, fields
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import yaml  # noqa: E402

from .cli import USER_ERRORS, check_hyperparams, fail  # noqa: E402
from .config import ConfigError, apply_overrides, load_raw, parse_config, parse_override  # noqa: E402
from .paths import CONFIG_DIR, prog, results_dir  # noqa: E402

BACKENDS = ("rllib", "sb3")
SEARCH_KINDS = ("uniform", "loguniform", "choice")
SPEC_FILE = "sweep.yaml"
SWEEPS_DIR = CONFIG_DIR / "sweeps"
"""The shipped sweep files (``NAME.yml``; a subfolder, so that they are not listed as run configs)."""


def shipped_sweeps() -> list[str]:
    return sorted(p.stem for p in SWEEPS_DIR.glob("*.yml"))


def load_sweep_raw(name_or_path) -> dict:
    """The mapping of a sweep file: a path, or the name of a shipped one (``agents/configs/sweeps/NAME.yml``)."""
    p = Path(name_or_path)
    if not p.is_file():
        p = SWEEPS_DIR / f"{p.name.removesuffix('.yml')}.yml"
        if not p.is_file():
            raise FileNotFoundError(f"no sweep file {str(name_or_path)!r}: not a file, and not a shipped sweep "
                                    f"(shipped: {', '.join(shipped_sweeps())})")
    raw = yaml.safe_load(p.read_text()) or {}
    if not isinstance(raw, dict):
        raise ConfigError(f"{p}: the top level must be a mapping")
    raw.setdefault("name", p.stem)
    return raw


@dataclass(frozen=True)
class SweepConfig:
    """A sweep file (module docstring)."""

    base: str
    name: str = "sweep"
    backend: str = "rllib"
    set: dict = field(default_factory=dict)
    grid: dict = field(default_factory=dict)
    search: dict = field(default_factory=dict)
    num_samples: int = 1
    seeds: list = field(default_factory=lambda: [0])
    eval: dict = field(default_factory=dict)
    resources: dict = field(default_factory=dict)
    checkpoint_every: int = 5  # RLlib iterations between the checkpoints reported to Tune

    def eval_settings(self) -> dict:
        e = {"episodes": 5, "episode_length_s": 2.0, "profiles": None, "seed": 1000, "compare": "zero",
             "pose_source": "vision", **self.eval}
        return e

    def param_keys(self) -> list[str]:
        return list(self.grid) + [k for k in self.search if k not in self.grid]


def parse_sweep(raw: dict) -> tuple[SweepConfig, dict]:
    """The sweep and the base run config's raw mapping (every trial's config is checked before Tune starts)."""
    if not isinstance(raw, dict):
        raise ConfigError("a sweep file must be a mapping")
    allowed = {f.name for f in fields(SweepConfig)}
    for k in raw:
        if k not in allowed:
            raise ConfigError(f"unknown sweep key {k!r}; allowed: {sorted(allowed)}")
    if "base" not in raw:
        raise ConfigError("missing required sweep key 'base' (a run config: path or shipped name)")
    s = SweepConfig(**raw)
    if s.backend not in BACKENDS:
        raise ConfigError(f"backend must be one of {BACKENDS}, got {s.backend!r}")
    for key in ("set", "grid", "search", "eval", "resources"):
        if not isinstance(getattr(s, key), dict):
            raise ConfigError(f"{key} must be a mapping, got {getattr(s, key)!r}")
    for k, v in s.grid.items():
        if not isinstance(v, list) or not v:
            raise ConfigError(f"grid.{k} must be a non-empty list of values, got {v!r}")
    for k, v in s.search.items():
        if not isinstance(v, dict) or len(v) != 1 or next(iter(v)) not in SEARCH_KINDS:
            raise ConfigError(f"search.{k} must be one of {{uniform: [lo, hi]}}, {{loguniform: [lo, hi]}}, "
                              f"{{choice: [...]}}, got {v!r}")
    if not isinstance(s.seeds, list) or not s.seeds or not all(isinstance(x, int) and not isinstance(x, bool)
                                                                 for x in s.seeds):
        raise ConfigError(f"seeds must be a non-empty list of integers, got {s.seeds!r}")
    if isinstance(s.num_samples, bool) or not isinstance(s.num_samples, int) or s.num_samples < 1:
        raise ConfigError(f"num_samples must be an integer >= 1, got {s.num_samples!r}")
    for k in s.eval:
        if k not in s.eval_settings():
            raise ConfigError(f"unknown sweep key 'eval.{k}'; allowed: {sorted(s.eval_settings())}")
    if s.eval_settings()["episodes"] < 1:
        raise ConfigError("eval.episodes must be >= 1")
    for k in s.resources:
        if k not in ("cpus_per_trial", "max_concurrent"):
            raise ConfigError(f"unknown sweep key 'resources.{k}'; allowed: ['cpus_per_trial', 'max_concurrent']")
    base = apply_overrides(load_raw(s.base), [(k.split("."), v) for k, v in s.set.items()])
    for point in [{}, *_corners(s)]:  # every grid value (and the search bounds) parses, in range
        check_hyperparams(trial_config(s, base, point, s.seeds[0])[0].hyperparams)
    return s, base


def _corners(s: SweepConfig):
    for k, values in s.grid.items():
        for v in values:
            yield {k: v}
    for k, spec in s.search.items():
        (kind, args), = spec.items()
        for v in (args if kind == "choice" else args[:2]):
            yield {k: v}


def trial_config(s: SweepConfig, base: dict, params: dict, seed: int):
    """The parsed config of one trial: ``(RunConfig, RLlibSection or None)``."""
    raw = apply_overrides(base, [(k.split("."), v) for k, v in params.items()] + [(["seed"], int(seed))])
    if s.backend == "rllib":
        from .rllib.config import parse_rllib_config

        return parse_rllib_config(raw)
    raw.pop("rllib", None)
    return parse_config(raw), None


# --------------------------------------------------------------------------- one trial (a Tune function)
def _held_out(run_dir: Path, ev: dict) -> dict:
    """Held-out evaluation of a trained run and of the ``compare`` baseline on the same episodes."""
    from .evaluate import AgentSpec, evaluate, summarize_profiles

    common = dict(profiles=ev["profiles"], episodes=int(ev["episodes"]), seed=int(ev["seed"]),
                  pose_source=ev["pose_source"], episode_length_s=float(ev["episode_length_s"]))
    spec = AgentSpec(run_dir)
    res = summarize_profiles(evaluate(spec, **common))["all"]
    out = {"force_rmse_n": res["force_rmse_n"], "moment_rmse_nm": res["moment_rmse_nm"],
           "return_mean": res["return_mean"]}
    if ev.get("compare"):
        cspec = AgentSpec(baseline=ev["compare"])
        cspec.env_kwargs, cspec.env_id = copy.deepcopy(spec.env_kwargs), spec.env_id
        base = summarize_profiles(evaluate(cspec, **common))["all"]
        out["baseline_force_rmse_n"] = base["force_rmse_n"]
        out["force_ratio"] = res["force_rmse_n"] / base["force_rmse_n"] if base["force_rmse_n"] > 0 else math.nan
    return out


def run_trial(config: dict) -> None:
    """Tune function trainable: train the trial's config into ``<trial dir>/run``, evaluate, report."""
    from ray import tune

    s = SweepConfig(**config["sweep"])
    cfg, section = trial_config(s, config["base"], config["params"], config["seed"])
    run_dir = Path(tune.get_context().get_trial_dir()) / "run"
    run_dir.mkdir(parents=True, exist_ok=True)
    if s.backend == "rllib":
        from .rllib.train import init_ray, run_training, write_run_files

        init_ray()  # inside the trial: Ray is up; registers the env creator
        write_run_files(cfg, section, run_dir, command=f"agents.sweep trial {config['params']} seed {config['seed']}")
        ckpt = tune.get_checkpoint()
        state = {"n": 0}

        def report(metrics, algo):
            state["n"] += 1
            m = {k.replace("/", "_"): v for k, v in metrics.items()}
            if state["n"] % max(int(s.checkpoint_every), 1) == 0:
                with tempfile.TemporaryDirectory() as d:
                    algo.save_to_path(d)
                    tune.report(m, checkpoint=tune.Checkpoint.from_directory(d))
            else:
                tune.report(m)

        if ckpt is not None:
            with ckpt.as_directory() as d:
                run_training(cfg, section, run_dir, report=report, restore=Path(d))
        else:
            run_training(cfg, section, run_dir, report=report)
    else:
        from .train import train

        train(cfg, run_dir, command="agents.sweep trial", overwrite=True)
    summary = yaml.safe_load((run_dir / "summary.yaml").read_text())
    tune.report({"env_steps": int(summary["timesteps"]), "done_training": 1, **_held_out(run_dir, s.eval_settings())})


# --------------------------------------------------------------------------- the sweep
def _param_space(s: SweepConfig, base: dict) -> dict:
    from ray import tune

    params = {k: tune.grid_search(list(v)) for k, v in s.grid.items()}
    for k, spec in s.search.items():
        (kind, args), = spec.items()
        params[k] = (tune.choice(list(args)) if kind == "choice" else
                     (tune.uniform if kind == "uniform" else tune.loguniform)(float(args[0]), float(args[1])))
    return {"sweep": {f.name: getattr(s, f.name) for f in fields(SweepConfig)}, "base": base, "params": params,
            "seed": tune.grid_search(list(s.seeds))}


def _resources(s: SweepConfig, base: dict):
    from ray import tune

    main = float(s.resources.get("cpus_per_trial", 1.0))
    bundles = [{"CPU": main}]
    if s.backend == "rllib":
        cfg, section = trial_config(s, base, {}, s.seeds[0])
        bundles += [{"CPU": float(section.num_cpus_per_env_runner)}] * section.runners(cfg)
    return tune.PlacementGroupFactory(bundles)


def run_sweep(s: SweepConfig, base: dict, out: Path, resume: bool = False):
    """Run (or, ``resume``, continue) the sweep in ``out``; returns the rows of the results table."""
    from ray import tune

    out = Path(out).resolve()
    trainable = tune.with_resources(run_trial, _resources(s, base))
    exp = out / "tune"
    if resume:
        tuner = tune.Tuner.restore(str(exp / s.name), trainable=trainable, resume_unfinished=True,
                                   resume_errored=True)
    else:
        out.mkdir(parents=True, exist_ok=True)
        (out / SPEC_FILE).write_text(yaml.safe_dump({f.name: getattr(s, f.name) for f in fields(SweepConfig)},
                                                    sort_keys=False))
        max_c = int(s.resources.get("max_concurrent", 0)) or None
        tuner = tune.Tuner(trainable, param_space=_param_space(s, base),
                           tune_config=tune.TuneConfig(num_samples=s.num_samples, max_concurrent_trials=max_c),
                           run_config=tune.RunConfig(name=s.name, storage_path=str(exp), verbose=1,
                                                     failure_config=tune.FailureConfig(max_failures=0)))
    grid = tuner.fit()
    rows = []
    for r in grid:
        m, c = r.metrics or {}, r.config or {}
        name = Path(r.path).name if r.path else "?"
        row = {"trial": "_".join(name.split("_")[2:4]) or name,
               **{k: c.get("params", {}).get(k) for k in s.param_keys()}, "seed": c.get("seed")}
        for k in ("env_steps", "force_rmse_n", "moment_rmse_nm", "baseline_force_rmse_n", "force_ratio"):
            row[k] = m.get(k) if m.get("done_training") else None
        row["status"] = "ok" if m.get("done_training") else f"error: {r.error}" if r.error else "unfinished"
        rows.append(row)
    rows.sort(key=lambda row: ([str(row[k]) for k in s.param_keys()], row["seed"]))
    write_tables(s, rows, out)
    return rows


def setting_stats(s: SweepConfig, rows: list[dict], key: str = "force_ratio") -> list[dict]:
    """Per setting (the parameters without the seed): n, mean and standard error (std / sqrt(n), ddof 1)."""
    groups: dict[tuple, list[float]] = {}
    for row in rows:
        if row.get(key) is not None:
            groups.setdefault(tuple(row[k] for k in s.param_keys()), []).append(float(row[key]))
    out = []
    for g, v in groups.items():
        a = np.array(v)
        se = float(a.std(ddof=1) / math.sqrt(len(a))) if len(a) > 1 else math.nan
        out.append({**dict(zip(s.param_keys(), g)), "n": len(a), "mean": float(a.mean()), "se": se})
    return out


def _fmt(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) else "" if v is None else str(v)


def write_tables(s: SweepConfig, rows: list[dict], out: Path) -> None:
    """``results.csv``, ``results.md`` (trials, then per-setting mean ± SE of the force ratio) and ``results.png``."""
    cols = list(rows[0]) if rows else []
    with open(out / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        w.writerows(rows)
    lines = [f"# {s.name} ({s.backend}, base {s.base})", "", "| " + " | ".join(cols) + " |",
             "|" + "|".join("---" for _ in cols) + "|"]
    lines += ["| " + " | ".join(_fmt(r[c]) for c in cols) + " |" for r in rows]
    stats = setting_stats(s, rows)
    if stats:
        keys = s.param_keys()
        lines += ["", "force RMSE / baseline per setting (mean ± standard error over seeds):", "",
                  "| " + " | ".join(keys + ["n", "mean", "SE"]) + " |", "|" + "|".join("---" for _ in keys + [1, 2, 3]) + "|"]
        lines += ["| " + " | ".join([_fmt(st[k]) for k in keys] + [str(st["n"]), f"{st['mean']:.4f}",
                                                                    f"{st['se']:.4f}"]) + " |" for st in stats]
    (out / "results.md").write_text("\n".join(lines) + "\n")
    if stats:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(1.6 + 1.4 * len(stats), 3.2))
        labels = [", ".join(_fmt(st[k]) for k in s.param_keys()) or "all" for st in stats]
        x = np.arange(len(stats))
        ax.bar(x, [st["mean"] for st in stats], yerr=[0 if math.isnan(st["se"]) else st["se"] for st in stats],
               color="#9ab", capsize=4)
        for i, st in enumerate(stats):
            pts = [r["force_ratio"] for r in rows if r.get("force_ratio") is not None
                   and tuple(r[k] for k in s.param_keys()) == tuple(st[k] for k in s.param_keys())]
            ax.plot([i] * len(pts), pts, "k.", ms=6)
        ax.axhline(1.0, color="0.5", lw=0.8, ls="--")
        ax.set_xticks(x, labels, fontsize=8)
        ax.set_ylabel("force RMSE / baseline")
        ax.set_title(f"{s.name} ({s.backend})", fontsize=9)
        fig.tight_layout()
        fig.savefig(out / "results.png", dpi=120)
        plt.close(fig)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=prog("mepam-sweep", "agents.sweep"), description=__doc__.split("\n\n")[0])
    p.add_argument("sweep", nargs="?", help="sweep YAML file (a path or a shipped name: residual_gate)")
    p.add_argument("--resume", metavar="DIR", help="continue the interrupted sweep in DIR (its sweep.yaml)")
    p.add_argument("--out", "-o", help="output directory (default: results/sweep/<name>)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a sweep key (dotted; e.g. set.total_timesteps=2000, seeds=[0,1])")
    p.add_argument("--address", help="an existing Ray cluster (default: a local Ray instance)")
    p.add_argument("--num-cpus", type=float, help="CPUs of the local Ray instance (default: all cores)")
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if bool(args.sweep) == bool(args.resume):
            raise ValueError("give a sweep file or --resume DIR (not both)")
        if args.resume:
            out = Path(args.resume)
            if not (out / SPEC_FILE).is_file():
                raise FileNotFoundError(f"--resume {out}: no {SPEC_FILE} there (not a sweep directory)")
            raw = yaml.safe_load((out / SPEC_FILE).read_text())
        else:
            raw = load_sweep_raw(args.sweep)
        raw = apply_overrides(raw, [parse_override(o) for o in args.overrides])
        s, base = parse_sweep(raw)
        if not args.resume:
            out = Path(args.out) if args.out else results_dir("sweep") / s.name
            if out.exists() and any(out.iterdir()):
                raise FileExistsError(f"output directory {out} exists; --resume {out} continues it, --out for another")
        from .rllib.train import require_ray

        require_ray()
    except (ConfigError, ModuleNotFoundError, *USER_ERRORS) as e:
        return fail(e)
    from .rllib.train import init_ray

    try:
        init_ray(args.address, args.num_cpus)
    except ConnectionError as e:
        return fail(e)
    rows = run_sweep(s, base, out, resume=bool(args.resume))
    print((out / "results.md").read_text())
    print(f"sweep directory: {out}")
    return 0 if all(r["status"] == "ok" for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
