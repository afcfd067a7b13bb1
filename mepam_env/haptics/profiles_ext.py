"""Profiles beyond plain waveforms: band-limited random force, path-following intent, paper replay.

Registered in :mod:`.profiles` as ``band_limited_random``, ``follow_path`` and ``paper``.
"""

from __future__ import annotations

import math
from dataclasses import InitVar, dataclass

import numpy as np

from .. import validation as _v
from .env_base import HOME_CENTROID_M
from .profile_base import PAPER_ACTUATOR_GAINS, HandCommand, Profile, paper_actuator_trajectory


def _per_axis(owner: str, name: str, value, unit: str) -> tuple[float, float, float]:
    """A scalar (same for x, y, z) or 3 entries, all finite and >= 0."""
    if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        value = (value, value, value)
    return _v.vec3(owner, name, value, unit, nonneg_entries=True)


@dataclass(frozen=True)
class BandLimitedRandom(Profile):
    """Random-phase multisine: a random force (and moment) with no content above ``cutoff_hz``.

    Each of the 6 axes is ``sum_k a_k sin(2 pi f_k t + phi_k)`` over the harmonics
    ``f_k = k / period_s <= cutoff_hz`` (k >= 1, so zero mean). ``(a_k, phi_k)`` come
    from complex Gaussian draws (so the signal is close to Gaussian, with a flat
    spectrum up to the cutoff), rescaled so each axis has exactly the requested RMS
    over one period. The signal repeats every ``period_s``; over one period its
    spectrum is exactly zero above the cutoff (no leakage).

    Randomness only from ``rng`` (constructor) or :meth:`reset`; :meth:`command`
    raises ``RuntimeError`` until one was given.
    """

    rms_force_n: tuple = (1.0, 1.0, 1.0)
    rms_moment_nm: tuple = (0.0, 0.0, 0.0)
    cutoff_hz: float = 2.0
    period_s: float = 20.0
    rng: InitVar[np.random.Generator | None] = None

    uses_rng = True

    def __post_init__(self, rng) -> None:
        o = "BandLimitedRandom"
        object.__setattr__(self, "rms_force_n", _per_axis(o, "rms_force_n", self.rms_force_n, "N"))
        object.__setattr__(self, "rms_moment_nm", _per_axis(o, "rms_moment_nm", self.rms_moment_nm, "N m"))
        object.__setattr__(self, "period_s", _v.positive(o, "period_s", self.period_s, "s"))
        object.__setattr__(self, "cutoff_hz", _v.scalar(o, "cutoff_hz", self.cutoff_hz, lo=1.0 / self.period_s,
                                                        hi=1.0e4, unit="Hz (at least one harmonic 1/period_s)"))
        n = int(math.floor(self.cutoff_hz * self.period_s + 1e-9))
        object.__setattr__(self, "_omega", 2.0 * math.pi * np.arange(1, n + 1) / self.period_s)
        object.__setattr__(self, "_amp", None)
        object.__setattr__(self, "_phase", None)
        if rng is not None:
            self.reset(rng)

    @property
    def frequencies_hz(self) -> np.ndarray:
        """The harmonics ``f_k`` (Hz)."""
        return self._omega / (2.0 * math.pi)

    def reset(self, rng: np.random.Generator | None = None) -> None:
        """Draw a new realisation from ``rng`` (a ``numpy.random.Generator``; required)."""
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"BandLimitedRandom.reset: rng must be a numpy.random.Generator, got {rng!r}")
        g = rng.standard_normal((2, 6, len(self._omega)))
        c = g[0] + 1j * g[1]  # all 6 axes always drawn: the force draw does not depend on the moment RMS
        amp = np.abs(c)
        rms = np.array(self.rms_force_n + self.rms_moment_nm)
        amp *= (rms / np.sqrt(0.5 * np.sum(amp * amp, axis=1)))[:, None]
        object.__setattr__(self, "_amp", amp)
        object.__setattr__(self, "_phase", np.angle(c))

    def realisation(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The drawn realisation ``(omega_k (n,) rad/s, a_k (6, n), phi_k (6, n) rad)`` (read-only
        views; None before the first draw): axis ``j`` is ``sum_k a_jk sin(omega_k t + phi_jk)``."""
        if self._amp is None:
            return None
        out = []
        for a in (self._omega, self._amp, self._phase):
            v = a.view()
            v.flags.writeable = False
            out.append(v)
        return tuple(out)

    def command(self, t_s: float) -> HandCommand:
        if self._amp is None:
            raise RuntimeError("BandLimitedRandom has no realisation: pass rng= at construction or call reset(rng)")
        w = np.sum(self._amp * np.sin(self._omega * float(t_s) + self._phase), axis=1)
        return HandCommand(w[:3], w[3:], None)


@dataclass(frozen=True)
class FollowPath(Profile):
    """Intent: the anchor moves along a path starting at ``start_m`` (default the home centroid).

    With ``tau = max(0, t - t_start_s)`` and ``w = 2 pi frequency_hz``:

    * ``circle``: ``start + r ((cos w tau - 1) u + sin w tau v)``, a circle of radius
      ``size_m`` through the start in the plane of ``u`` and ``v`` (v is made orthogonal to u);
    * ``line``: ``start + (L / 2) (1 - cos w tau) u``, back and forth over ``L = size_m``
      (starts and turns with zero velocity).

    No external force: the hand's own spring-damper pulls it toward the anchor.
    """

    shape: str = "circle"
    start_m: tuple = tuple(float(c) for c in HOME_CENTROID_M)
    size_m: float = 0.02
    frequency_hz: float = 0.25
    direction_u: tuple = (1.0, 0.0, 0.0)
    direction_v: tuple = (0.0, 1.0, 0.0)
    t_start_s: float = 0.0

    def __post_init__(self) -> None:
        o = "FollowPath"
        if not (isinstance(self.shape, str) and self.shape in ("circle", "line")):  # not an array's ambiguous truth
            raise ValueError(f"FollowPath.shape must be 'circle' or 'line', got {self.shape!r}")
        object.__setattr__(self, "start_m", _v.vec3(o, "start_m", self.start_m, "m"))
        object.__setattr__(self, "size_m", _v.scalar(o, "size_m", self.size_m, lo=0.0, hi=0.2, lo_open=True,
                                                     unit="m"))
        object.__setattr__(self, "frequency_hz", _v.scalar(o, "frequency_hz", self.frequency_hz, lo=0.0, hi=20.0,
                                                           lo_open=True, unit="Hz"))
        object.__setattr__(self, "t_start_s", _v.nonneg(o, "t_start_s", self.t_start_s, "s"))
        u = np.array(_v.vec3(o, "direction_u", self.direction_u, unit_norm=True))
        v = np.array(_v.vec3(o, "direction_v", self.direction_v, unit_norm=True))
        v = v - (v @ u) * u
        if self.shape == "circle" and not np.linalg.norm(v) > 1e-6:
            raise ValueError("FollowPath.direction_v must not be parallel to direction_u (circle plane)")
        object.__setattr__(self, "direction_u", tuple(u.tolist()))
        object.__setattr__(self, "direction_v", tuple((v / max(np.linalg.norm(v), 1e-300)).tolist()))

    def _uv(self, t_s: float):
        """Coefficients of u and v in the anchor offset and in its velocity."""
        w = 2.0 * math.pi * self.frequency_hz
        tau = max(0.0, float(t_s) - self.t_start_s)
        c, s, moving = math.cos(w * tau), math.sin(w * tau), float(t_s) > self.t_start_s
        r = self.size_m
        if self.shape == "circle":
            return (r * (c - 1.0), r * s), ((-r * w * s, r * w * c) if moving else (0.0, 0.0))
        return (0.5 * r * (1.0 - c), 0.0), (0.5 * r * w * s, 0.0)

    def anchor_m(self, t_s: float) -> np.ndarray:
        """Anchor position (F0, m)."""
        (a, b), _ = self._uv(t_s)
        p, u, v = self.start_m, self.direction_u, self.direction_v
        return np.array([p[0] + a * u[0] + b * v[0], p[1] + a * u[1] + b * v[1], p[2] + a * u[2] + b * v[2]])

    def anchor_velocity_m_s(self, t_s: float) -> np.ndarray:
        """Anchor velocity (F0, m/s), for a hand damper acting on the relative velocity."""
        _, (a, b) = self._uv(t_s)
        u, v = self.direction_u, self.direction_v
        return np.array([a * u[0] + b * v[0], a * u[1] + b * v[1], a * u[2] + b * v[2]])

    def command(self, t_s: float) -> HandCommand:
        return HandCommand(np.zeros(3), np.zeros(3), self.anchor_m(t_s))


@dataclass(frozen=True)
class PaperTrajectory(Profile):
    """Marker: replay the paper's actuator trajectory ``q_dot = k sin(w t)`` (no user force).

    The environment drives the actuators with :meth:`actuator_trajectory` (offsets from
    the start configuration); :meth:`command` is zero with no intent.
    """

    gains_rad_s: tuple = PAPER_ACTUATOR_GAINS
    omega_rad_s: float = 1.0

    replays_actuator_trajectory = True

    def __post_init__(self) -> None:
        try:
            k = np.asarray(self.gains_rad_s, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            k = np.array([])
        if k.shape != (6,) or not np.all(np.isfinite(k)):
            raise ValueError(f"PaperTrajectory.gains_rad_s must be 6 finite numbers (rad/s) for "
                             f"[q1a, q1b, q2a, q2b, q3a, q3b], got {self.gains_rad_s!r}")
        object.__setattr__(self, "gains_rad_s", tuple(k.tolist()))
        object.__setattr__(self, "omega_rad_s",
                           _v.positive("PaperTrajectory", "omega_rad_s", self.omega_rad_s, "rad/s"))

    def actuator_trajectory(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """``(q(t) - q(0), q_dot(t))``, (6,) each; see :func:`paper_actuator_trajectory`."""
        return paper_actuator_trajectory(t_s, self.gains_rad_s, self.omega_rad_s)

    def command(self, t_s: float) -> HandCommand:
        return HandCommand(np.zeros(3), np.zeros(3), None)


__all__ = ["BandLimitedRandom", "FollowPath", "PaperTrajectory"]
