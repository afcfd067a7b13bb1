"""Episode roll-outs and transparency metrics of MEPaM-Haptic-v0 (shared by evaluation and benchmarks).

Stable API:

* :func:`run_episode` ``(env, agent, seed, deterministic=True) -> EpisodeResult``: one episode of a
  plain (non-vectorised) Gymnasium env; ``agent`` has the SB3 ``predict(obs, state, episode_start,
  deterministic) -> (action, state)`` interface (a trained model wrapped by :class:`NormalizedAgent`,
  or a baseline of :mod:`agents.baselines`).
* :func:`run_episodes` ``(env, agent, n, seed=0) -> list[EpisodeResult]``: seeds ``seed, seed+1, ...``.
* :func:`episode_metrics` ``(infos) -> dict``: the metrics of one episode from its list of ``info`` dicts.
* :func:`summarize` ``(results) -> dict``: metrics over several episodes (:data:`METRIC_KEYS`).

The wrench RMSE is that of the *vector* error: ``sqrt(mean_t |f_felt(t) - f_ideal(t)|^2)`` (N) and the
same for the moment (N m); :func:`summarize` pools the squared errors of all steps of all episodes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

METRIC_KEYS = ("force_rmse_n", "moment_rmse_nm", "return_mean", "length_mean", "est_err_mm", "est_err_deg",
               "saturation", "terminated_frac")
"""Keys of :func:`summarize` shown in tables (it also has ``*_std``, ``n_episodes`` and ``steps``)."""


@dataclass
class EpisodeResult:
    """Per-step arrays of one episode (``T`` steps; step ``t`` is the info returned by the t-th ``step``)."""

    times_s: np.ndarray  # (T,)
    wrench_felt: np.ndarray  # (T, 6) force (N), moment (N m)
    wrench_ideal: np.ndarray  # (T, 6)
    wrench_desired: np.ndarray  # (T, 6) F_d at the estimated pose (before the residual)
    estimation_error_m: np.ndarray  # (T,)
    estimation_error_rad: np.ndarray  # (T,)
    torques: np.ndarray  # (T, 6) motor torques (N m)
    saturation: np.ndarray  # (T,) fraction of motors at their limit
    rewards: np.ndarray  # (T,)
    actions: np.ndarray  # (T, 6)
    episode_return: float
    length: int
    terminated: bool
    termination: str = ""
    profile: str = ""
    task: str = ""
    seed: int | None = None
    wall_time_s: float = 0.0
    extra: dict = field(default_factory=dict)

    @property
    def force_error(self) -> np.ndarray:
        """(T, 3) felt - ideal force (N)."""
        return self.wrench_felt[:, :3] - self.wrench_ideal[:, :3]

    @property
    def moment_error(self) -> np.ndarray:
        """(T, 3) felt - ideal moment (N m)."""
        return self.wrench_felt[:, 3:] - self.wrench_ideal[:, 3:]

    def metrics(self) -> dict[str, float]:
        """The per-episode metrics (same keys as :func:`episode_metrics`)."""
        return _metrics(self.wrench_felt, self.wrench_ideal, self.estimation_error_m, self.estimation_error_rad,
                        self.saturation, self.episode_return, self.length, self.terminated)


def _rms_norm(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(e * e, axis=1)))) if len(e) else float("nan")


def _metrics(felt, ideal, ep, er, sat, ret, length, terminated) -> dict[str, float]:
    felt, ideal = np.asarray(felt, float).reshape(-1, 6), np.asarray(ideal, float).reshape(-1, 6)
    e = felt - ideal
    return {
        "force_rmse_n": _rms_norm(e[:, :3]),
        "moment_rmse_nm": _rms_norm(e[:, 3:]),
        "return": float(ret),
        "length": int(length),
        "est_err_mm": float(np.mean(ep) * 1e3) if len(ep) else float("nan"),
        "est_err_deg": float(np.degrees(np.mean(er))) if len(er) else float("nan"),
        "saturation": float(np.mean(sat)) if len(sat) else float("nan"),
        "terminated": float(bool(terminated)),
    }


def episode_metrics(infos: Sequence[dict], rewards: Sequence[float] | None = None,
                    terminated: bool = False) -> dict[str, float]:
    """Metrics of one episode from the ``info`` dicts of its steps (not the reset's).

    ``rewards`` defaults to ``info["reward"]``. Keys: ``force_rmse_n``, ``moment_rmse_nm``, ``return``,
    ``length``, ``est_err_mm`` (mean position error of the estimate), ``est_err_deg``, ``saturation``
    (mean fraction of saturated motors), ``terminated`` (0/1).
    """
    felt = np.array([i["wrench_felt"] for i in infos], float).reshape(-1, 6)
    ideal = np.array([i["wrench_ideal"] for i in infos], float).reshape(-1, 6)
    r = [i.get("reward", 0.0) for i in infos] if rewards is None else rewards
    return _metrics(felt, ideal, [i["estimation_error_m"] for i in infos],
                    [i["estimation_error_rad"] for i in infos], [i["saturation"] for i in infos],
                    float(np.sum(r)), len(infos), terminated)


def run_episode(env, agent, seed: int | None = None, deterministic: bool = True, frame_fn=None,
                max_steps: int | None = None) -> EpisodeResult:
    """Roll out one episode of ``env`` (a plain Gymnasium env) with ``agent.predict``.

    ``frame_fn(env, t)``, if given, is called after the reset (t = 0) and after every step (t = step
    count), e.g. to record video frames. ``max_steps`` caps the length (default: until the env ends).
    """
    t0 = time.perf_counter()
    obs, info = env.reset(seed=seed)
    if frame_fn is not None:
        frame_fn(env, 0)
    state = None
    start = np.ones(1, dtype=bool)
    cols: dict[str, list] = {k: [] for k in ("t", "felt", "ideal", "des", "ep", "er", "tau", "sat", "r", "a")}
    terminated = False
    termination = ""
    n = 0
    while True:
        action, state = agent.predict(obs, state=state, episode_start=start, deterministic=deterministic)
        start = np.zeros(1, dtype=bool)
        obs, reward, terminated, truncated, info = env.step(action)
        n += 1
        cols["t"].append(info["time_s"])
        cols["felt"].append(info["wrench_felt"])
        cols["ideal"].append(info["wrench_ideal"])
        cols["des"].append(info["wrench_desired"])
        cols["ep"].append(info["estimation_error_m"])
        cols["er"].append(info["estimation_error_rad"])
        cols["tau"].append(info["torques"])
        cols["sat"].append(info["saturation"])
        cols["r"].append(float(reward))
        cols["a"].append(np.asarray(action, float).reshape(-1))
        if frame_fn is not None:
            frame_fn(env, n)
        if terminated or truncated or (max_steps is not None and n >= max_steps):
            termination = info.get("termination", "")
            break
    arr = {k: np.asarray(v, float) for k, v in cols.items()}
    return EpisodeResult(
        times_s=arr["t"], wrench_felt=arr["felt"].reshape(-1, 6), wrench_ideal=arr["ideal"].reshape(-1, 6),
        wrench_desired=arr["des"].reshape(-1, 6), estimation_error_m=arr["ep"], estimation_error_rad=arr["er"],
        torques=arr["tau"].reshape(-1, 6), saturation=arr["sat"], rewards=arr["r"], actions=arr["a"],
        episode_return=float(arr["r"].sum()), length=n, terminated=bool(terminated), termination=termination,
        profile=str(info.get("profile", "")), task=str(info.get("task", "")), seed=seed,
        wall_time_s=time.perf_counter() - t0)


def run_episodes(env, agent, n: int, seed: int = 0, deterministic: bool = True, **kw) -> list[EpisodeResult]:
    """``n`` episodes with seeds ``seed, seed + 1, ...`` (so every agent sees the same episodes)."""
    return [run_episode(env, agent, seed + k, deterministic, **kw) for k in range(n)]


def summarize(results: Sequence[EpisodeResult]) -> dict[str, float]:
    """Metrics over episodes: RMSEs pooled over all steps (plus the std of the per-episode RMSEs), the
    other metrics as means over steps (estimation error, saturation) or episodes (return, length)."""
    if not results:
        raise ValueError("summarize needs at least one EpisodeResult")
    per = [r.metrics() for r in results]
    fe = np.concatenate([r.force_error for r in results])
    me = np.concatenate([r.moment_error for r in results])
    ep = np.concatenate([r.estimation_error_m for r in results])
    er = np.concatenate([r.estimation_error_rad for r in results])
    sat = np.concatenate([r.saturation for r in results])

    def col(k):
        return np.array([p[k] for p in per], float)

    return {
        "n_episodes": len(results),
        "steps": int(sum(r.length for r in results)),
        "force_rmse_n": _rms_norm(fe),
        "force_rmse_n_std": float(col("force_rmse_n").std()),
        "moment_rmse_nm": _rms_norm(me),
        "moment_rmse_nm_std": float(col("moment_rmse_nm").std()),
        "return_mean": float(col("return").mean()),
        "return_std": float(col("return").std()),
        "length_mean": float(col("length").mean()),
        "est_err_mm": float(ep.mean() * 1e3) if len(ep) else float("nan"),
        "est_err_deg": float(np.degrees(er.mean())) if len(er) else float("nan"),
        "saturation": float(sat.mean()) if len(sat) else float("nan"),
        "terminated_frac": float(col("terminated").mean()),
    }


class NormalizedAgent:
    """A trained SB3 model with its (frozen) VecNormalize observation statistics, as an ``agent``.

    ``obs_rms`` is a ``VecNormalize`` (its ``normalize_obs`` is used; eval mode is not needed since
    this never updates it) or None (observations passed through).
    """

    def __init__(self, model: Any, vec_normalize: Any = None) -> None:
        self.model = model
        self.vec_normalize = vec_normalize

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = observation
        if self.vec_normalize is not None and self.vec_normalize.norm_obs:
            obs = self.vec_normalize.normalize_obs(obs)
        return self.model.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)
