"""RLlib run directories and checkpoints as evaluation agents (``agents.evaluate RUN_DIR`` loads them).

An RLlib run directory (written by :mod:`agents.rllib.train`) holds::

    config.yaml        resolved run config with its ``rllib`` section (parses back: agents.rllib.config)
    rllib.yaml         the RLlib settings the run used (algorithm config keys, dropped SB3 keys): the marker
    command.txt        the command line (and working directory)
    checkpoint/        final Algorithm checkpoint (``Algorithm.save_to_path``; also written on Ctrl-C)
    best_checkpoint/   the checkpoint with the best evaluation force RMSE (eval.enabled)
    checkpoints/       checkpoint_<env steps>/ every checkpoint.freq env steps
    eval.csv           the evaluations during training (env steps, force and moment RMSE)
    tb/                TensorBoard logs (tensorboard: true)
    summary.yaml       env steps done, wall time, steps/s, interrupted flag

:class:`RLlibPolicy` reads only two components of a checkpoint, without Ray running: the RLModule
(``learner_group/learner/rl_module/default_policy``, RLlib's ``RLModule.from_checkpoint``) and the state of
the ``MeanStdFilter`` observation connector (``env_runner/env_to_module_connector``), applied with RLlib's
own filter class. Actions: the inference distribution (deterministic: its mode) mapped to the action space
with RLlib's ``unsquash_action``, as RLlib's default module-to-env pipeline does.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

RLLIB_FILE = "rllib.yaml"
CHECKPOINT_DIR = "checkpoint"
BEST_CHECKPOINT_DIR = "best_checkpoint"
CHECKPOINTS_DIR = "checkpoints"
MODULE_PATH = ("learner_group", "learner", "rl_module", "default_policy")
FILTER_PATH = ("env_runner", "env_to_module_connector")


def is_rllib_run(run_dir) -> bool:
    """Whether ``run_dir`` was written by :mod:`agents.rllib.train` (it has ``rllib.yaml``)."""
    return (Path(run_dir) / RLLIB_FILE).is_file()


def checkpoint_path(run_dir, which: str = "final") -> Path:
    """``final`` (checkpoint/), ``best`` (best_checkpoint/, else the final one) or a checkpoint directory."""
    run_dir = Path(run_dir)
    if which == "final":
        p = run_dir / CHECKPOINT_DIR
    elif which == "best":
        p = run_dir / BEST_CHECKPOINT_DIR
        if not p.is_dir():
            p = run_dir / CHECKPOINT_DIR
    else:
        p = Path(which)
    if not (p / "rllib_checkpoint.json").is_file():
        raise FileNotFoundError(f"no RLlib checkpoint at {p} (--model: final, best or a checkpoint directory)")
    return p


def _filter_from_state(state: dict):
    """RLlib's ``MeanStdFilter`` (ray.rllib.utils.filter) rebuilt from the connector's ``get_state()``."""
    from ray.rllib.utils.filter import MeanStdFilter, RunningStat

    (agent_state,) = state.values()  # single agent: one entry (agent id None)
    f = MeanStdFilter(agent_state["shape"], demean=agent_state["de_mean_to_zero"],
                      destd=agent_state["de_std_to_one"], clip=agent_state["clip_by_value"])
    (stats,) = agent_state["running_stats"]
    f.running_stats = RunningStat.from_state(stats)
    return f


def find_filter_state(connector_state: dict) -> dict | None:
    """The MeanStdFilter's state inside an env-to-module pipeline state (None: no filter)."""
    for k, v in connector_state.items():
        if k.startswith("MeanStdFilter"):
            return v
    return None


class RLlibPolicy:
    """An RLlib RLModule (+ its observation filter) with the SB3 ``predict`` interface of
    :mod:`agents.metrics` (``NormalizedAgent(policy, None)`` passes observations through to it)."""

    def __init__(self, module, obs_filter=None) -> None:
        self.module = module
        self.obs_filter = obs_filter
        self.dist_cls = module.get_inference_action_dist_cls()

    @classmethod
    def from_checkpoint(cls, path) -> "RLlibPolicy":
        from ray.rllib.core.rl_module.rl_module import RLModule
        from ray.rllib.utils.checkpoints import Checkpointable

        path = Path(path)
        module = RLModule.from_checkpoint(str(path.joinpath(*MODULE_PATH)))
        module.train(False)  # torch inference mode (same as nn.Module.eval)
        obs_filter = None
        pipeline_dir = path.joinpath(*FILTER_PATH)
        if pipeline_dir.is_dir():  # the env-to-module pipeline, restored by RLlib, then its filter's state
            fs = find_filter_state(Checkpointable.from_checkpoint(str(pipeline_dir)).get_state())
            if fs is not None:
                obs_filter = _filter_from_state(fs)
        return cls(module, obs_filter)

    def filtered(self, observation) -> np.ndarray:
        """The observation as the module sees it (normalised and clipped by the frozen filter)."""
        obs = np.asarray(observation, np.float32)
        if self.obs_filter is not None:
            obs = self.obs_filter(obs, update=False)
        return np.asarray(obs, np.float32)

    def actions_of_filtered(self, obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
        """Actions (in the module's [-1, 1] space, before unsquashing) for a batch of filtered observations."""
        import torch

        with torch.no_grad():
            out = self.module.forward_inference({"obs": torch.as_tensor(np.atleast_2d(obs), dtype=torch.float32)})
            dist = self.dist_cls.from_logits(out["action_dist_inputs"])
            a = dist.to_deterministic().sample() if deterministic else dist.sample()
        return a.numpy()

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        from ray.rllib.utils.spaces.space_utils import unsquash_action

        a = self.actions_of_filtered(self.filtered(observation), deterministic)[0]
        a = unsquash_action(a, self.module.action_space)
        return np.asarray(a, np.float32), state


def load_rllib_run(run_dir, which: str = "final"):
    """``(RLlibPolicy, None, RunConfig)`` of an RLlib run directory (the triple of ``agents.runs.load_run``)."""
    from .config import parse_rllib_config

    run_dir = Path(run_dir)
    with open(run_dir / "config.yaml") as f:
        cfg, _ = parse_rllib_config(yaml.safe_load(f))
    return RLlibPolicy.from_checkpoint(checkpoint_path(run_dir, which)), None, cfg
