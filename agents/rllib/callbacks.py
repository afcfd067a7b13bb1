"""The RLlib callback of :mod:`agents.rllib.train`: force and moment RMSE of the training env steps, the
initial log std of the policy, and the env runner's seed for the held exploration noise
(:mod:`agents.rllib.noise`).

Each env runner, at the end of its ``sample()``, adds up the squared ``info["force_error_n"]`` and
``info["moment_error_nm"]`` of the steps it collected (every episode chunk, finished or not) and logs the
sums with RLlib's ``MetricsLogger`` (``reduce="sum"``: summed over the runners, per iteration). At the end
of an iteration :meth:`MEPaMCallback.on_train_result` turns them into the RMSEs ``env_runners/force_rmse_n``
and ``env_runners/moment_rmse_nm`` of the result dict, the same definition as ``rollout/force_rmse_n`` of the
SB3 path (:mod:`agents.callbacks`): ``sqrt(sum_t e_t^2 / n)`` over the steps since the last record.
"""

from __future__ import annotations

import math
from functools import partial

from ray.rllib.callbacks.callbacks import RLlibCallback

SUM_KEYS = ("mepam_force_sq_sum", "mepam_moment_sq_sum", "mepam_steps")
"""The per-iteration sums logged by the env runners (under ``env_runners`` in the result)."""


def chunk_sums(episodes) -> tuple[float, float, int]:
    """(sum of force_error_n^2, sum of moment_error_nm^2, steps) over the steps of episode chunks: the
    infos of a chunk are its start (a reset's or the previous chunk's last step: skipped) then one per step."""
    sf = sm = 0.0
    n = 0
    for ep in episodes:
        for info in ep.get_infos()[1:]:
            f, m = info.get("force_error_n"), info.get("moment_error_nm")
            if f is None or m is None:
                continue
            sf += float(f) ** 2
            sm += float(m) ** 2
            n += 1
    return sf, sm, n


def rmse_from_result(result: dict) -> tuple[float, float] | None:
    """``(force RMSE (N), moment RMSE (N m))`` from a train result's summed logs, None if no step was logged."""
    er = result.get("env_runners", {})
    n = er.get(SUM_KEYS[2], 0)
    if not n:
        return None
    return math.sqrt(er[SUM_KEYS[0]] / n), math.sqrt(er[SUM_KEYS[1]] / n)


def init_policy_head(learner, log_std_init=None, output_scale: float | None = None) -> float:
    """SB3's start of a PPO policy on the learner's module: the state-independent log std set to
    ``log_std_init`` (a scalar or one value per action dim; RLlib starts it at 0) and the mean's output
    layer scaled by ``output_scale`` with a zero bias (SB3's orthogonal init gives that layer gain 0.01: a
    residual policy starts near a zero action; RLlib's default init gives means of ~0.3). Returns the mean
    log std."""
    import torch

    module = learner.module["default_policy"]
    with torch.no_grad():
        if log_std_init is not None and not hasattr(module, "gsde_log_std"):  # gSDE's module sets its own L
            module.pi.log_std.copy_(torch.as_tensor(log_std_init, dtype=module.pi.log_std.dtype).expand_as(
                module.pi.log_std))  # FreeLogStdMLPHead's parameter
        if output_scale is not None:
            last = [m for m in module.pi.net.modules() if isinstance(m, torch.nn.Linear)][-1]
            last.weight.mul_(float(output_scale))
            last.bias.zero_()
        if hasattr(module, "gsde_log_std"):
            return float(module.gsde_log_std.mean())
        return float(module.pi.log_std.mean()) if hasattr(module.pi, "log_std") else float("nan")


class MEPaMCallback(RLlibCallback):
    """RMSE metrics (module docstring); on algorithm init, :func:`init_policy_head` with the model config's
    ``_log_std_init`` (``policy_kwargs.log_std_init``, or gSDE's measured per-step std:
    :func:`agents.rllib.config.held_noise_log_std`) and ``_pi_output_scale`` entries, then the
    weights are sent to the env runners."""

    def on_algorithm_init(self, *, algorithm, metrics_logger=None, **kwargs) -> None:
        mc = algorithm.config.model_config
        init, scale = mc.get("_log_std_init"), mc.get("_pi_output_scale")
        if init is None and scale is None:
            return
        algorithm.learner_group.foreach_learner(partial(init_policy_head, log_std_init=init, output_scale=scale))
        algorithm.env_runner_group.sync_weights(from_worker_or_learner_group=algorithm.learner_group,
                                                inference_only=True)

    def on_environment_created(self, *, env_runner=None, env=None, env_context=None, **kwargs) -> None:
        """Record the env runner's seed for its env, for the held exploration noise's factory
        (:class:`agents.rllib.noise.HeldNoiseFactory`, called right after this in the runner)."""
        from .noise import record_runner_seed

        if env_runner is not None and env is not None:
            record_runner_seed(env, env_runner.config.seed, env_runner.worker_index)

    def on_sample_end(self, *, env_runner=None, metrics_logger=None, samples=None, **kwargs) -> None:
        if metrics_logger is None or not samples:
            return
        sf, sm, n = chunk_sums(samples)
        for key, v in zip(SUM_KEYS, (sf, sm, n)):
            metrics_logger.log_value(key, v, reduce="sum")

    def on_train_result(self, *, algorithm=None, metrics_logger=None, result=None, **kwargs) -> None:
        rm = rmse_from_result(result or {})
        if rm is not None:
            result["env_runners"]["force_rmse_n"], result["env_runners"]["moment_rmse_nm"] = rm
