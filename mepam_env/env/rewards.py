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
        e = felt - ideal
        ef = float(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]) / self.force_scale_n ** 2
        em = float(e[3] * e[3] + e[4] * e[4] + e[5] * e[5]) / self.moment_scale_nm ** 2
        rt = -self.w_transparency * (ef + em)
        ra = -self.w_action * float(action @ action)
        return {"reward_transparency": rt, "reward_action": ra, "force_error_n": math.sqrt(ef) * self.force_scale_n,
                "moment_error_nm": math.sqrt(em) * self.moment_scale_nm, "reward": rt + ra}
