"""SB3 callbacks of :mod:`agents.train`: force and moment RMSE in TensorBoard, fixed evaluation episodes.

TensorBoard tags (besides SB3's own):

=========================  ===============================================================
``rollout/force_rmse_n``    felt-vs-ideal force RMSE over the training envs' steps since the
                            last record (``info["force_error_n"]``; recorded at the end of a
                            rollout once at least ``min_steps`` steps are in, and at the end)
``rollout/moment_rmse_nm``  the same for the moment (``info["moment_error_nm"]``)
``eval/force_rmse_n``       over every step of the evaluation's episodes
``eval/moment_rmse_nm``     the same for the moment
=========================  ===============================================================
"""

from __future__ import annotations

import math

from stable_baselines3.common.callbacks import BaseCallback, EvalCallback


class _RMSE:
    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        self.sq_force = self.sq_moment = 0.0
        self.n = 0

    def add(self, info: dict) -> None:
        f, m = info.get("force_error_n"), info.get("moment_error_nm")
        if f is not None and m is not None:
            self.sq_force += float(f) ** 2
            self.sq_moment += float(m) ** 2
            self.n += 1

    def record(self, logger, prefix: str) -> None:
        if self.n:
            logger.record(f"{prefix}/force_rmse_n", math.sqrt(self.sq_force / self.n))
            logger.record(f"{prefix}/moment_rmse_nm", math.sqrt(self.sq_moment / self.n))


class TransparencyLogger(BaseCallback):
    """``rollout/force_rmse_n`` and ``rollout/moment_rmse_nm`` from the training envs' infos; at the end of
    training it dumps the logger, so that a short run (fewer steps than one logging interval) still
    writes its statistics."""

    def __init__(self, min_steps: int = 1000) -> None:
        super().__init__()
        self.min_steps = int(min_steps)
        self._acc = _RMSE()

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", ()):
            self._acc.add(info)
        return True

    def _on_rollout_end(self) -> None:
        if self._acc.n >= self.min_steps:
            self._acc.record(self.logger, "rollout")
            self._acc.clear()

    def _on_training_end(self) -> None:
        self._acc.record(self.logger, "rollout")
        self._acc.clear()
        self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
        self.logger.dump(self.num_timesteps)


class FixedEpisodesEvalCallback(EvalCallback):
    """``EvalCallback`` whose eval env is wrapped in :class:`agents.runs.FixedEpisodes`: each evaluation
    restarts the episode list (so every evaluation runs the same episodes) and logs
    ``eval/force_rmse_n`` and ``eval/moment_rmse_nm`` over all their steps."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._acc = _RMSE()

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            self.eval_env.env_method("restart")
            self._acc.clear()
        return super()._on_step()

    def _log_success_callback(self, locals_: dict, globals_: dict) -> None:
        super()._log_success_callback(locals_, globals_)
        self._acc.add(locals_["info"])
        if locals_.get("done"):  # recorded before EvalCallback dumps the logger (the last record wins)
            self._acc.record(self.logger, "eval")


__all__ = ["FixedEpisodesEvalCallback", "TransparencyLogger"]
