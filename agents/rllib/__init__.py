"""The Ray path: RLlib training (:mod:`agents.rllib.train`), RLlib checkpoints as evaluation agents
(:mod:`agents.rllib.checkpoint`), the SB3-name -> RLlib-name mapping of the typed YAML configs
(:mod:`agents.rllib.config`), the force/moment RMSE callback (:mod:`agents.rllib.callbacks`) and the
throughput comparison with SB3 (:mod:`agents.rllib.throughput`). Ray Tune sweeps: :mod:`agents.sweep`.

Needs the ``[ray]`` extra, installed in its own virtualenv (``make venv-ray``: ``requirements-ray.lock``,
gymnasium 1.2.2 as ``ray[rllib]==2.60.0`` requires); see docs/ray.md. Importing this package does not
import ray: each module imports it where it is used, so the main venv can import the package.
"""
