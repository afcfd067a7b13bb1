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
Randomised profiles (:class:`BandLimitedRandom`, :class:`LightContact`, :class:`Tapping`) draw
only from the ``numpy.random.Generator`` given at construction or to :meth:`Profile.reset`;
their parameters are frozen, the drawn realisation is internal state.
:class:`PaperTrajectory` tells the environment to replay the paper's actuator
trajectory (:func:`paper_actuator_trajectory`) instead of simulating a user.
"""

from __future__ import annotations

import math
from dataclasses import InitVar, dataclass, fields
from types import MappingProxyType
from typing import ClassVar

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


class _Drawn(Profile):
    """A randomised profile whose realisation is a shaped profile with drawn parameters
    (:meth:`realisation`); :meth:`command` is that profile's."""

    uses_rng = True
    _ranges: ClassVar[tuple] = ()
    """(field, lowest, highest, unit) of each ``(low, high)`` range field (checked at construction)."""

    def __post_init__(self, rng) -> None:
        o = type(self).__name__
        for name, lo, hi, unit in self._ranges:
            object.__setattr__(self, name, _v.interval(o, name, getattr(self, name), lo, hi, unit))
        object.__setattr__(self, "direction", _v.vec3(o, "direction", self.direction, unit_norm=True))
        object.__setattr__(self, "_drawn", None)
        if rng is not None:
            self.reset(rng)

    def _draw(self, rng: np.random.Generator) -> ShapedProfile:
        raise NotImplementedError

    def reset(self, rng: np.random.Generator | None = None) -> None:
        """Draw a new realisation from ``rng`` (a ``numpy.random.Generator``; required)."""
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"{type(self).__name__}.reset: rng must be a numpy.random.Generator, got {rng!r}")
        object.__setattr__(self, "_drawn", self._draw(rng))

    def realisation(self) -> ShapedProfile | None:
        """The drawn profile (None before the first draw)."""
        return self._drawn

    def command(self, t_s: float) -> HandCommand:
        if self._drawn is None:
            raise RuntimeError(f"{type(self).__name__} has no realisation: pass rng= at construction or call "
                               f"reset(rng)")
        return self._drawn.command(t_s)


@dataclass(frozen=True)
class LightContact(_Drawn):
    """A light press: zero, then a constant push along ``direction`` of a level drawn uniformly in
    ``force_range_n`` (N) from an onset drawn uniformly in ``onset_range_s`` (s) on.

    Each realisation is the :class:`Step` with the drawn level and onset. A training profile for the
    light, steady contacts (0.3-1.5 N by default) that the wall task's held-out ``constant`` (1 N)
    tests and the default mix's ``step`` (2 N) and ``push_into_wall`` (3 N) do not cover.
    """

    force_range_n: tuple = (0.3, 1.5)
    onset_range_s: tuple = (0.0, 0.5)
    direction: tuple = (0.0, 0.0, -1.0)
    rng: InitVar[np.random.Generator | None] = None
    _ranges: ClassVar[tuple] = (("force_range_n", 0.0, 20.0, "N"), ("onset_range_s", 0.0, 1e4, "s"))

    def _draw(self, rng: np.random.Generator) -> Step:
        level = rng.uniform(*self.force_range_n)
        onset = rng.uniform(*self.onset_range_s)
        return Step(force_n=tuple(level * c for c in self.direction), t_step_s=onset)


@dataclass(frozen=True)
class Tapping(_Drawn):
    """Repeated taps: ``a sin(2 pi f t + phi)`` along ``direction`` (into the wall when positive),
    ``a`` drawn uniformly in ``amplitude_range_n`` (N), ``f`` log-uniformly in
    ``frequency_range_hz`` (Hz), ``phi`` uniformly in [0, 2 pi).

    Each realisation is the :class:`Sine` with the drawn values. A training profile for the
    make-and-break contacts (an impact every period) that the held-out ``chirp`` tests and the
    default mix's fixed 1 Hz ``sine`` covers at one frequency and phase only.
    """

    amplitude_range_n: tuple = (0.5, 1.5)
    frequency_range_hz: tuple = (0.5, 4.0)
    direction: tuple = (0.0, 0.0, -1.0)
    rng: InitVar[np.random.Generator | None] = None
    _ranges: ClassVar[tuple] = (("amplitude_range_n", 0.0, 20.0, "N"), ("frequency_range_hz", 1e-3, 500.0, "Hz"))

    def _draw(self, rng: np.random.Generator) -> Sine:
        a = rng.uniform(*self.amplitude_range_n)
        lo, hi = self.frequency_range_hz
        f = math.exp(rng.uniform(math.log(lo), math.log(hi)))
        phi = rng.uniform(0.0, 2.0 * math.pi)
        return Sine(force_n=tuple(a * c for c in self.direction), frequency_hz=f, phase_rad=phi)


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
    "light_contact": LightContact,
    "tapping": Tapping,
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
    "BandLimitedRandom", "PushIntoWall", "FollowPath", "PaperTrajectory", "LightContact", "Tapping",
    "PAPER_ACTUATOR_GAINS", "paper_actuator_trajectory", "PROFILES", "make_profile", "list_profiles",
]
