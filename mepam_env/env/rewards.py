"""Transparency reward of MEPaM-Haptic-v0.

The user should feel the virtual environment evaluated at the *true* pose:

    reward_transparency = -w_transparency * (|f_felt - f_ideal|^2 / force_scale_n^2
                                             + |m_felt - m_ideal|^2 / moment_scale_nm^2)
    reward_action       = -w_action * |action|^2
    reward              = reward_transparency + reward_action

``felt`` is the grip wrench the device exerts on the hand (measured in the
simulation), ``ideal`` the virtual environment's wrench at the true pose and twist.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from numba import njit


@dataclass(frozen=True)
class RewardConfig:
    """Weights and normalisation of the reward terms."""

    w_transparency: float = 1.0
    w_action: float = 0.01
    force_scale_n: float = 1.0
    moment_scale_nm: float = 0.05

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ValueError(f"RewardConfig.{f.name} must be a finite number >= 0, got {v!r}")
        for name in ("force_scale_n", "moment_scale_nm"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"RewardConfig.{name} must be > 0, got {getattr(self, name)!r}")

    def terms(self, felt: np.ndarray, ideal: np.ndarray, action: np.ndarray) -> dict[str, float]:
        rt, ra, fe, me = reward_terms(felt, ideal, action, self.w_transparency, self.w_action, self.force_scale_n,
                                self.moment_scale_nm)
        return {"reward_transparency": rt, "reward_action": ra, "force_error_n": fe, "moment_error_nm": me,
                "reward": rt + ra}


@njit(cache=True)
def reward_terms(felt, ideal, action, w_t, w_a, force_scale, moment_scale):
    """(reward_transparency, reward_action, force_error_n, moment_error_nm) of the module docstring."""
    ef = em = aa = 0.0
    for k in range(3):
        ef += (felt[k] - ideal[k]) ** 2
        em += (felt[3 + k] - ideal[3 + k]) ** 2
    for k in range(action.shape[0]):
        aa += action[k] * action[k]
    rt = -w_t * (ef / force_scale ** 2 + em / moment_scale ** 2)
    return rt, -w_a * aa, math.sqrt(ef), math.sqrt(em)
