"""The compiled form of the built-in user profiles: :func:`compile_profile` (``_profile_kernels``).

The env's scenario (:class:`mepam_env.env.task.Scenario`) evaluates a compiled profile with one
kernel call that writes the user's wrench (and an intent profile's anchor) into the simulator's
buffers; a user's own :class:`~mepam_env.haptics.Profile` subclass, and :class:`PaperTrajectory`
(the env replays actuator motions for it), keep their Python ``command``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _profile_kernels as _pk
from .profile_base import Profile
from .profiles import Chirp, ConstantForce, LightContact, PulseTrain, PushIntoWall, Ramp, Sine, Step, Tapping
from .profiles_ext import BandLimitedRandom, FollowPath


@dataclass(frozen=True)
class CompiledProfile:
    """A packed profile: ``kind`` and ``prm`` of :mod:`~mepam_env.haptics._profile_kernels`,
    ``n`` (MULTISINE harmonics) and ``scratch`` (its buffer). Packed at one realisation: compile a
    randomised profile again after its :meth:`~mepam_env.haptics.Profile.reset`."""

    source: Profile
    kind: int
    prm: np.ndarray
    n: int
    scratch: np.ndarray

    def command(self, t_s: float, anchor_offset_m=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray | None,
                                                                            np.ndarray | None]:
        """(wrench (6,) N and N m, anchor + ``anchor_offset_m`` (3,) m or None, anchor twist
        ``(0, v)`` (6,) or None) at ``t_s``, through the kernel (for checks against ``command``)."""
        w, anchor, vel = np.empty(6), np.empty(3), np.empty(6)
        has = _pk.hand_command(self.kind, self.prm, self.n, float(t_s), np.asarray(anchor_offset_m, np.float64),
                               w, anchor, vel, self.scratch)
        return (w, anchor, vel) if has else (w, None, None)


_SHAPED = {ConstantForce: (_pk.CONSTANT, ()), Step: (_pk.STEP, ("t_step_s",)),
           Ramp: (_pk.RAMP, ("t_start_s", "duration_s")), Sine: (_pk.SINE, ("frequency_hz", "phase_rad")),
           Chirp: (_pk.CHIRP, ("f0_hz", "f1_hz", "duration_s")),
           PulseTrain: (_pk.PULSE, ("period_s", "width_s", "t_start_s"))}


def _pack(p: Profile) -> tuple[int, list[float], int] | None:
    t = type(p)
    if t in (LightContact, Tapping):  # their drawn realisation is a shaped profile
        drawn = p.realisation()
        return None if drawn is None else _pack(drawn)
    if t in _SHAPED:
        kind, names = _SHAPED[t]
        off = getattr(p, "offset_n", (0.0, 0.0, 0.0))
        return kind, [*p.force_n, *p.moment_nm, *off, *(getattr(p, n) for n in names)], 0
    if t is PushIntoWall:
        return _pk.PUSH, [*p.direction, p.peak_force_n, p.ramp_s, p.t_start_s, p.hold_s], 0
    if t is FollowPath:
        return _pk.FOLLOW, [*p.start_m, *p.direction_u, *p.direction_v, p.size_m, p.frequency_hz, p.t_start_s,
                            0.0 if p.shape == "circle" else 1.0], 0
    if t is BandLimitedRandom:
        realisation = p.realisation()
        if realisation is None:
            return None
        omega, amp, phase = realisation
        return _pk.MULTISINE, [*omega, *amp.reshape(-1), *phase.reshape(-1)], len(omega)
    return None


def compile_profile(profile: Profile) -> CompiledProfile | None:
    """The compiled form of a built-in profile (exact class, not a subclass); None for any other
    (and for a randomised profile without a realisation)."""
    if not isinstance(profile, Profile) or isinstance(profile, type):
        return None
    packed = _pack(profile)
    if packed is None:
        return None
    kind, row, n = packed
    prm = np.array(row, dtype=np.float64)
    prm.setflags(write=False)
    return CompiledProfile(profile, kind, prm, n, np.zeros(max(1, 6 * n)))


__all__ = ["CompiledProfile", "compile_profile"]
