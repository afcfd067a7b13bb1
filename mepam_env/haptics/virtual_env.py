"""Virtual environments ``Z_env`` of the haptic loop (DESIGN.md section 6): public API.

Each environment is a frozen dataclass (SI parameters, validated) with::

    env.wrench(position_m (3,), velocity_m_s (3,), rotation (3, 3) | None,
               angular_velocity_rad_s (3,) | None) -> np.ndarray (6,)  # [F (N), M (N m)]
    env.penetration_m(position_m) -> float      # contact depth, 0 without a surface
    env.potential_j(position_m, rotation=None)  # energy of the conservative part
    env.wrench_batch(positions (N, 3), velocities (N, 3), ...) -> (N, 6)

The avatar point is the platform centroid in F0; the force acts there and the
moment is about it, in F0 (details in :mod:`.env_base` and :mod:`.contacts`).
Environments compose: ``wall + spring`` or ``Composite((a, b, c))`` sum wrenches.
:func:`compile_virtual_env` packs a built-in environment (or a composite of them) for the
compiled wrench of the control loop (:mod:`._kernels`), bit-identical to ``wrench``.

Kinds (registry names): ``free`` :class:`FreeSpace`, ``wall`` :class:`PlaneWall`,
``sphere`` :class:`Sphere`, ``box`` :class:`Box`, ``spring`` :class:`Spring`,
``viscous`` :class:`ViscousField`. The class defaults sit around the workspace
(home centroid ~ (0.056, -0.015, 0.18) m): a floor at z = 0.17 m, a ball 2 cm to
the side, a block whose top is z = 0.17 m, a spring to the home pose.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from types import MappingProxyType

import numpy as np

from .. import validation as _v
from . import _kernels as _hk
from .contacts import Box, PlaneWall, Sphere
from .env_base import (DEFAULT_CONTROL_DT_S, HOME_CENTROID_M, HOME_ROTATION, PASSIVITY_MARGIN, Composite,
                       FreeSpace, Spring, ViscousField, VirtualEnv, passivity_min_damping)

VIRTUAL_ENVS = MappingProxyType({
    "free": FreeSpace,
    "wall": PlaneWall,
    "sphere": Sphere,
    "box": Box,
    "spring": Spring,
    "viscous": ViscousField,
})
"""Registry: name -> environment class (read-only)."""

_DAMPING_OF = {
    "stiffness_n_per_m": "damping_ns_per_m",
    "rotational_stiffness_nm_per_rad": "rotational_damping_nms_per_rad",
}


def list_virtual_envs() -> list[str]:
    """Registered environment names."""
    return list(VIRTUAL_ENVS)


def virtual_env_defaults(name: str, dt_s: float = DEFAULT_CONTROL_DT_S) -> dict:
    """Constructor arguments :func:`make_virtual_env` uses for ``name`` without overrides."""
    return {f.name: getattr(make_virtual_env(name, dt_s=dt_s), f.name) for f in fields(VIRTUAL_ENVS[name])}


def make_virtual_env(name: str, *, dt_s: float = DEFAULT_CONTROL_DT_S, **kwargs) -> VirtualEnv:
    """Build a registered environment; ``kwargs`` override the class defaults.

    A damping that is not given is set by the passivity rule
    ``b = PASSIVITY_MARGIN * K * dt_s / 2`` from the (given or default) stiffness,
    translational and rotational alike (at 1 kHz this reproduces the class defaults).

    Raises:
        ValueError: unknown name, unknown parameter, or a parameter out of range.
    """
    if not isinstance(name, str):
        raise TypeError(f"name must be a virtual environment name (a str, one of {', '.join(VIRTUAL_ENVS)}), "
                        f"got {name!r}")
    if name not in VIRTUAL_ENVS:
        raise ValueError(f"unknown virtual environment {name!r}; valid names: {', '.join(VIRTUAL_ENVS)}")
    cls = VIRTUAL_ENVS[name]
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(kwargs) - set(known))
    if unknown:
        raise ValueError(f"{cls.__name__} has no parameter(s) {unknown}; valid: {sorted(known)}")
    _v.positive("make_virtual_env", "dt_s", dt_s, "s")
    for k_name, b_name in _DAMPING_OF.items():
        if k_name in known and b_name in known and b_name not in kwargs:
            try:
                k = _v.nonneg(cls.__name__, k_name, kwargs.get(k_name, known[k_name].default))
            except ValueError:
                continue  # the class constructor reports the bad stiffness
            kwargs[b_name] = PASSIVITY_MARGIN * passivity_min_damping(k, dt_s)
    return cls(**kwargs)


@dataclass(frozen=True, eq=False)
class CompiledVirtualEnv:
    """A built-in environment packed for :func:`mepam_env.haptics._kernels.venv_wrench`
    (``kinds`` int64 (n,), ``prm`` float64 (n, N_PRM), ``composite``: sum the parts)."""

    source: VirtualEnv
    kinds: np.ndarray
    prm: np.ndarray
    composite: bool

    def wrench(self, position_m, velocity_m_s, rotation=None, angular_velocity_rad_s=None) -> np.ndarray:
        """:meth:`VirtualEnv.wrench` through the compiled kernel, (6,)."""
        out = np.empty(6)
        rot = np.eye(3) if rotation is None else np.ascontiguousarray(rotation, dtype=np.float64).reshape(3, 3)
        w = np.zeros(3) if angular_velocity_rad_s is None else np.asarray(angular_velocity_rad_s, np.float64)
        _hk.venv_wrench(self.kinds, self.prm, self.composite, np.asarray(position_m, np.float64).reshape(3),
                        np.asarray(velocity_m_s, np.float64).reshape(3), rot, rotation is not None, w.reshape(3), out)
        return out


def _pack(env: VirtualEnv) -> tuple[int, list[float]] | None:
    """(kind, parameter row) of a built-in environment (exact class), None for any other."""
    t = type(env)
    if t is FreeSpace:
        return _hk.FREE, []
    if t is ViscousField:
        return _hk.VISCOUS, [env.damping_ns_per_m, env.angular_damping_nms_per_rad]
    if t is Spring:
        ra_t = np.array(env.anchor_rotation, dtype=np.float64).T
        return _hk.SPRING, [env.stiffness_n_per_m, env.damping_ns_per_m, *env.anchor_m,
                            env.rotational_stiffness_nm_per_rad, env.rotational_damping_nms_per_rad, 0.0, 0.0,
                            *ra_t.reshape(9).tolist()]
    if t is PlaneWall:
        offset = sum(a * b for a, b in zip(env.point_m, env.normal))  # as PlaneWall computes it
        return _hk.WALL, [*env.normal, offset, env.stiffness_n_per_m, env.damping_ns_per_m]
    if t is Sphere:
        return _hk.SPHERE, [*env.center_m, env.radius_m, env.stiffness_n_per_m, env.damping_ns_per_m,
                            1.0 if env.inside else 0.0]
    if t is Box:
        axes = [env.rotation[i][j] for j in range(3) for i in range(3)]  # axis j = column j of rotation
        return _hk.BOX, [*env.center_m, *env.half_extents_m, env.stiffness_n_per_m, env.damping_ns_per_m,
                         1.0 if env.inside else 0.0, *axes]
    return None


def compile_virtual_env(env: VirtualEnv) -> CompiledVirtualEnv | None:
    """The compiled form of a built-in environment or a :class:`Composite` of built-in ones;
    ``None`` for anything else (a user subclass keeps its Python ``wrench``)."""
    parts = env.parts if type(env) is Composite else (env,)
    packed = [_pack(part) for part in parts]
    if any(x is None for x in packed) or not packed:
        if type(env) is Composite and not parts:
            return CompiledVirtualEnv(env, np.array([_hk.FREE], np.int64), np.zeros((1, _hk.N_PRM)), True)
        return None
    prm = np.zeros((len(packed), _hk.N_PRM))
    for i, (_, row) in enumerate(packed):
        prm[i, :len(row)] = row
    kinds = np.array([k for k, _ in packed], dtype=np.int64)
    for a in (kinds, prm):
        a.setflags(write=False)
    return CompiledVirtualEnv(env, kinds, prm, type(env) is Composite)


__all__ = [
    "DEFAULT_CONTROL_DT_S", "PASSIVITY_MARGIN", "HOME_CENTROID_M", "HOME_ROTATION",
    "passivity_min_damping", "VirtualEnv", "FreeSpace", "ViscousField", "Spring", "Composite",
    "PlaneWall", "Sphere", "Box", "VIRTUAL_ENVS", "make_virtual_env", "list_virtual_envs",
    "virtual_env_defaults", "CompiledVirtualEnv", "compile_virtual_env",
]
