"""Base of the user-hand profiles: :class:`HandCommand`, :class:`Profile`, the paper's trajectory.

See :mod:`.profiles` for the conventions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from .. import validation as _v

PAPER_ACTUATOR_GAINS = (0.001, 0.001, 0.001, 0.1, 0.05, 0.01)
"""Paper section IV: ``q_dot = k sin t`` (rad/s) for ``[q1a, q1b, q2a, q2b, q3a, q3b]``."""

ZERO3 = (0.0, 0.0, 0.0)


def paper_actuator_trajectory(t_s: float, gains=PAPER_ACTUATOR_GAINS, omega_rad_s: float = 1.0):
    """The paper's actuator input ``q_dot = k sin(w t)``, relative to the start (w = 1 rad/s in the paper).

    Returns:
        ``(q(t) - q(0), q_dot(t))``, each (6,) in rad and rad/s, order ``[q1a, q1b, q2a, q2b, q3a, q3b]``;
        ``q(t) - q(0) = k (1 - cos(w t)) / w``.
    """
    k = np.asarray(gains, dtype=float)
    return k * ((1.0 - math.cos(omega_rad_s * t_s)) / omega_rad_s), k * math.sin(omega_rad_s * t_s)


class HandCommand(NamedTuple):
    """What the user does at one instant (F0, SI)."""

    force_n: np.ndarray
    moment_nm: np.ndarray
    anchor_m: np.ndarray | None


class Profile:
    """Base of the profiles: ``command(t_s)``, ``reset(rng)`` (no-op unless randomised)."""

    uses_rng: ClassVar[bool] = False
    replays_actuator_trajectory: ClassVar[bool] = False

    def command(self, t_s: float) -> HandCommand:
        raise NotImplementedError

    def reset(self, rng: np.random.Generator | None = None) -> None:
        """Start a new realisation (randomised profiles); deterministic profiles ignore ``rng``."""


@dataclass(frozen=True)
class ShapedProfile(Profile):
    """``force = s(t) force_n``, ``moment = s(t) moment_nm`` (plus ``offset_n`` where defined)."""

    force_n: tuple = (0.0, 0.0, -1.0)
    moment_nm: tuple = ZERO3

    def __post_init__(self) -> None:
        o = type(self).__name__
        object.__setattr__(self, "force_n", _v.vec3(o, "force_n", self.force_n, "N"))
        object.__setattr__(self, "moment_nm", _v.vec3(o, "moment_nm", self.moment_nm, "N m"))
        self._check(o)

    def _check(self, o: str) -> None:
        pass

    def _shape(self, t: float) -> float:
        return 1.0

    def command(self, t_s: float) -> HandCommand:
        s = self._shape(float(t_s))
        f, m = self.force_n, self.moment_nm
        off = getattr(self, "offset_n", ZERO3)
        return HandCommand(np.array([off[0] + s * f[0], off[1] + s * f[1], off[2] + s * f[2]]),
                           np.array([s * m[0], s * m[1], s * m[2]]), None)


__all__ = ["PAPER_ACTUATOR_GAINS", "paper_actuator_trajectory", "HandCommand", "Profile"]
