"""SB3's generalised state-dependent exploration (gSDE) as an RLlib PPO ``RLModule`` (new API stack).

SB3's gSDE (``use_sde: true``, ``full_std``, no ``expln``, features not learned) explores with

    a = mu(s) + z(s) @ W,     W_jk ~ N(0, sigma_jk^2) held for ``sde_sample_freq`` steps per env,
    sigma = exp(L),           L: a learnt (n_features x n_actions) matrix, initialised to ``log_std_init``,

where ``z(s)`` are the policy's last hidden features (64 tanh units for the shipped config), detached from
the graph for the noise and its std. PPO's learner sees the per-step Gaussian of that noise,
``N(mu(s), std(s)^2)`` with ``std_k(s) = sqrt(sum_j z_j(s)^2 sigma_jk^2 + 1e-6)`` (SB3's epsilon): its
probability ratio and entropy are computed with it. Unlike the held noise with a free log std
(:mod:`agents.rllib.noise`, ``rllib.sde_noise: held``), the std depends on the state through ``z(s)`` and
is learnt per feature, which is what SB3 trains the shipped residual config with.

:class:`GSDEPPOTorchRLModule` is RLlib's ``DefaultPPOTorchRLModule`` with the log std of its action
distribution inputs replaced by ``log std(s)`` above (the mean is the first half of the pi head's output;
the head is built without a free log std and its second half is unused), one more parameter ``gsde_log_std``
(L), and, in its exploration and
inference forward passes, the detached features under :data:`LATENT` for the module-to-env noise piece
(:class:`agents.rllib.noise.HeldGaussianNoise` with ``state_dependent=True``), which keeps ``W``'s
standard-normal factor per env slot and emits ``mu + z @ (E * sigma)``. Its weights start as SB3's
(:func:`sb3_orthogonal_init`), since gSDE's std at the start scales with the size of the features.
"""

from __future__ import annotations

import numpy as np
import torch
from ray.rllib.algorithms.ppo.torch.default_ppo_torch_rl_module import DefaultPPOTorchRLModule
from ray.rllib.core.columns import Columns
from ray.rllib.core.models.base import ACTOR, CRITIC, ENCODER_OUT

LATENT = "gsde_latent"
"""The module output (exploration and inference passes) with the detached policy features ``z(s)``."""

VAR_EPSILON = 1e-6
"""SB3's ``StateDependentNoiseDistribution.epsilon``, added to the variance."""

LOG_STD_KEY = "_log_std_init"
"""The model config entry with L's initial value (``policy_kwargs.log_std_init``; SB3's default 0)."""


def gsde_log_std(latent: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """Per-step log std ``0.5 log(z^2 @ exp(2 L) + eps)`` (batch, n_actions) of features ``z`` (batch, n)."""
    return 0.5 * torch.log(latent.pow(2) @ torch.exp(2.0 * log_std) + VAR_EPSILON)


def gsde_noise(latent: np.ndarray, eps: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """The held noise ``z @ (E * sigma)`` (n_actions,) for features ``z`` (n,), standard-normal ``E`` and
    ``sigma = exp(L)`` (n, n_actions): a draw of ``z @ W`` with ``W_jk ~ N(0, sigma_jk^2)``."""
    return np.asarray(latent, np.float64) @ (np.asarray(eps, np.float64) * sigma)


class GSDEPPOTorchRLModule(DefaultPPOTorchRLModule):
    """PPO's default torch module with gSDE's state-dependent std (module docstring)."""

    def setup(self):
        super().setup()
        n_features = int(self.model_config["fcnet_hiddens"][-1])
        n_actions = int(np.prod(self.action_space.shape))
        init = float(self.model_config.get(LOG_STD_KEY, 0.0))
        self.gsde_log_std = torch.nn.Parameter(torch.full((n_features, n_actions), init))
        sb3_orthogonal_init(self)

    def _dist_inputs(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        out = self.pi(features)
        mean = out[..., : self.gsde_log_std.shape[1]]
        latent = features.detach()  # SB3's learn_features=False
        return torch.cat([mean, gsde_log_std(latent, self.gsde_log_std)], dim=-1), latent

    def _forward(self, batch, **kwargs):
        out = {}
        enc = self.encoder(batch)
        if Columns.STATE_OUT in enc:
            out[Columns.STATE_OUT] = enc[Columns.STATE_OUT]
        out[Columns.ACTION_DIST_INPUTS], out[LATENT] = self._dist_inputs(enc[ENCODER_OUT][ACTOR])
        return out

    def _forward_train(self, batch, **kwargs):
        out = {}
        enc = self.encoder(batch)
        out[Columns.EMBEDDINGS] = enc[ENCODER_OUT][CRITIC]  # for the value function (as the parent's)
        if Columns.STATE_OUT in enc:
            out[Columns.STATE_OUT] = enc[Columns.STATE_OUT]
        out[Columns.ACTION_DIST_INPUTS] = self._dist_inputs(enc[ENCODER_OUT][ACTOR])[0]
        return out


def sb3_orthogonal_init(module) -> None:
    """SB3's ``ortho_init`` of an actor-critic MLP: hidden layers orthogonal with gain sqrt(2), the policy
    mean's output layer gain 0.01 (a residual policy starts near a zero action), the value output gain 1,
    zero biases. gSDE's std scales with the hidden features, so their size at the start is SB3's too."""
    hidden = float(np.sqrt(2.0))
    for part, out_gain in (("encoder", hidden), ("pi", 0.01), ("vf", 1.0)):
        layers = [m for m in getattr(module, part).modules() if isinstance(m, torch.nn.Linear)]
        for i, layer in enumerate(layers):  # a head's hidden layers (if any) get the hidden gain
            torch.nn.init.orthogonal_(layer.weight, gain=out_gain if i == len(layers) - 1 else hidden)
            torch.nn.init.zeros_(layer.bias)
