"""Scripted user-hand profiles (the user ``Z_h^-1`` of DESIGN.md section 6).

The simulated hand is a mass-spring-damper body coupled to the handle. A
profile says what the user does over time::

    profile.command(t_s) -> HandCommand(force_n (3,), moment_nm (3,), anchor_m (3,) | None)

* ``force_n`` / ``moment_nm``: external wrench the user applies to the hand body (F0, N, N m).
* ``anchor_m``: intent; the hand is pulled toward this moving point (F0, m) by the
  hand's own spring-damper. ``None`` = no intent (the hand only feels the force).

Force profiles are a scalar waveform ``s(t)`` times the vectors ``force_n`` and
``moment_nm``. Time starts at 0 at the episode start. Magnitudes default to a few
N (a desktop device: 2 N m motors on ~0.14 m arms give some 10 N at the handle).
Randomised profiles (:class:`BandLimitedRandom`) draw only from the
``numpy.random.Generator`` given at construction or to :meth:`Profile.reset`;
their parameters are frozen, the drawn realisation is internal state.
:class:`PaperTrajectory` tells the environment to replay the paper's actuator
trajectory (:func:`paper_actuator_trajectory`) instead of simulating a user.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from types import MappingProxyType

import numpy as np

from .. import validation as _v
from .profile_base import ZERO3, PAPER_ACTUATOR_GAINS, HandCommand, Profile, ShapedProfile, paper_actuator_trajectory
from .profiles_ext import BandLimitedRandom, FollowPath, PaperTrajectory


@dataclass(frozen=True)
class ConstantForce(ShapedProfile):
    """Constant push ``force_n`` (default 1 N down)."""


@dataclass(frozen=True)
class Step(ShapedProfile):
    """Zero, then ``force_n`` from ``t_step_s`` on."""

    force_n: tuple = (0.0, 0.0, -2.0)
    t_step_s: float = 0.5

    def _check(self, o):
        object.__setattr__(self, "t_step_s", _v.nonneg(o, "t_step_s", self.t_step_s, "s"))

    def _shape(self, t):
        return 1.0 if t >= self.t_step_s else 0.0


@dataclass(frozen=True)
class Ramp(ShapedProfile):
    """Linear rise from 0 at ``t_start_s`` to ``force_n`` after ``duration_s``, then hold."""

    force_n: tuple = (0.0, 0.0, -3.0)
    t_start_s: float = 0.0
    duration_s: float = 1.0

    def _check(self, o):
        object.__setattr__(self, "t_start_s", _v.nonneg(o, "t_start_s", self.t_start_s, "s"))
        object.__setattr__(self, "duration_s", _v.positive(o, "duration_s", self.duration_s, "s"))

    def _shape(self, t):
        return min(1.0, max(0.0, (t - self.t_start_s) / self.duration_s))


@dataclass(frozen=True)
class Sine(ShapedProfile):
    """``offset_n + force_n sin(2 pi f t + phase)`` (moment: ``moment_nm sin(...)``)."""

    force_n: tuple = (0.0, 0.0, 1.0)
    frequency_hz: float = 1.0
    phase_rad: float = 0.0
    offset_n: tuple = ZERO3

    def _check(self, o):
        object.__setattr__(self, "frequency_hz", _v.positive(o, "frequency_hz", self.frequency_hz, "Hz"))
        object.__setattr__(self, "phase_rad", _v.scalar(o, "phase_rad", self.phase_rad, unit="rad"))
        object.__setattr__(self, "offset_n", _v.vec3(o, "offset_n", self.offset_n, "N"))

    def _shape(self, t):
        return math.sin(2.0 * math.pi * self.frequency_hz * t + self.phase_rad)


@dataclass(frozen=True)
class Chirp(ShapedProfile):
    """Linear sweep ``sin(2 pi (f0 t + (f1 - f0) t^2 / (2 D)))`` on ``[0, D]``, zero after ``D``.

    Instantaneous frequency ``f(t) = f0 + (f1 - f0) t / D`` (:meth:`instantaneous_frequency_hz`).
    """

    force_n: tuple = (0.0, 0.0, 1.0)
    f0_hz: float = 0.1
    f1_hz: float = 10.0
    duration_s: float = 10.0

    def _check(self, o):
        object.__setattr__(self, "f0_hz", _v.scalar(o, "f0_hz", self.f0_hz, lo=0.0, hi=500.0, unit="Hz"))
        object.__setattr__(self, "f1_hz", _v.scalar(o, "f1_hz", self.f1_hz, lo=0.0, hi=500.0, unit="Hz"))
        object.__setattr__(self, "duration_s", _v.positive(o, "duration_s", self.duration_s, "s"))

    def instantaneous_frequency_hz(self, t_s: float) -> float:
        return self.f0_hz + (self.f1_hz - self.f0_hz) * t_s / self.duration_s

    def _shape(self, t):
        if not 0.0 <= t <= self.duration_s:
            return 0.0
        return math.sin(2.0 * math.pi * (self.f0_hz * t + 0.5 * (self.f1_hz - self.f0_hz) * t * t / self.duration_s))


@dataclass(frozen=True)
class PulseTrain(ShapedProfile):
    """``force_n`` during the first ``width_s`` of every ``period_s``, from ``t_start_s`` on; else 0."""

    force_n: tuple = (0.0, 0.0, -2.0)
    period_s: float = 1.0
    width_s: float = 0.2
    t_start_s: float = 0.0

    def _check(self, o):
        object.__setattr__(self, "period_s", _v.positive(o, "period_s", self.period_s, "s"))
        object.__setattr__(self, "width_s", _v.scalar(o, "width_s", self.width_s, lo=0.0, hi=self.period_s,
                                                      lo_open=True, unit="s (0 < width <= period_s)"))
        object.__setattr__(self, "t_start_s", _v.nonneg(o, "t_start_s", self.t_start_s, "s"))

    def _shape(self, t):
        return 1.0 if t >= self.t_start_s and (t - self.t_start_s) % self.period_s < self.width_s else 0.0


@dataclass(frozen=True)
class PushIntoWall(Profile):
    """Push toward a floor: force ramps 0 -> ``peak_force_n`` along ``direction`` over ``ramp_s``
    from ``t_start_s``, holds for ``hold_s`` (default forever), then releases (0)."""

    peak_force_n: float = 3.0
    ramp_s: float = 1.0
    t_start_s: float = 0.0
    hold_s: float = math.inf
    direction: tuple = (0.0, 0.0, -1.0)

    def __post_init__(self) -> None:
        o = "PushIntoWall"
        object.__setattr__(self, "peak_force_n", _v.nonneg(o, "peak_force_n", self.peak_force_n, "N"))
        object.__setattr__(self, "ramp_s", _v.positive(o, "ramp_s", self.ramp_s, "s"))
        object.__setattr__(self, "t_start_s", _v.nonneg(o, "t_start_s", self.t_start_s, "s"))
        object.__setattr__(self, "hold_s", _v.scalar(o, "hold_s", self.hold_s, lo=0.0, unit="s", allow_inf=True))
        object.__setattr__(self, "direction", _v.vec3(o, "direction", self.direction, unit_norm=True))

    def command(self, t_s: float) -> HandCommand:
        t = float(t_s) - self.t_start_s
        s = 0.0 if t >= self.ramp_s + self.hold_s else self.peak_force_n * min(1.0, max(0.0, t / self.ramp_s))
        d = self.direction
        return HandCommand(np.array([s * d[0], s * d[1], s * d[2]]), np.zeros(3), None)


PROFILES = MappingProxyType({
    "constant": ConstantForce,
    "step": Step,
    "ramp": Ramp,
    "sine": Sine,
    "chirp": Chirp,
    "pulse_train": PulseTrain,
    "band_limited_random": BandLimitedRandom,
    "push_into_wall": PushIntoWall,
    "follow_path": FollowPath,
    "paper": PaperTrajectory,
})
"""Registry: name -> profile class (read-only)."""


def list_profiles() -> list[str]:
    """Registered profile names."""
    return list(PROFILES)


def make_profile(name: str, rng: np.random.Generator | None = None, **kwargs) -> Profile:
    """Build a registered profile; ``kwargs`` override the defaults, ``rng`` seeds randomised ones.

    Raises:
        ValueError: unknown name, unknown parameter, or a parameter out of range.
    """
    if not isinstance(name, str):
        raise TypeError(f"name must be a profile name (a str, one of {', '.join(PROFILES)}), got {name!r}")
    if name not in PROFILES:
        raise ValueError(f"unknown profile {name!r}; valid names: {', '.join(PROFILES)}")
    cls = PROFILES[name]
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(kwargs) - known)
    if unknown:
        raise ValueError(f"{cls.__name__} has no parameter(s) {unknown}; valid: {sorted(known)}")
    return cls(**kwargs, rng=rng) if cls.uses_rng else cls(**kwargs)


__all__ = [
    "HandCommand", "Profile", "ConstantForce", "Step", "Ramp", "Sine", "Chirp", "PulseTrain",
    "BandLimitedRandom", "PushIntoWall", "FollowPath", "PaperTrajectory", "PAPER_ACTUATOR_GAINS",
    "paper_actuator_trajectory", "PROFILES", "make_profile", "list_profiles",
]
