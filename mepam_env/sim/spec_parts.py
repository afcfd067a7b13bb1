"""Small ``MjSpec`` building blocks of the MEPaM model: visual-only geoms, hinges, explicit inertia."""

from __future__ import annotations

import mujoco
import numpy as np

from .leg_geometry import mat2quat


def poly(linear: float) -> np.ndarray:
    """MuJoCo 4 stiffness/damping coefficients: the linear term only (no higher-order terms)."""
    return np.array([float(linear), 0.0, 0.0])


def box_inertia(m: float, a: float, b: float, c: float) -> list[float]:
    """Principal inertia of a box of sides a, b, c along x, y, z."""
    return [m * (b * b + c * c) / 12.0, m * (a * a + c * c) / 12.0, m * (a * a + b * b) / 12.0]


def set_inertial(body, mass: float, ipos, inertia) -> None:
    body.mass = float(mass)
    body.ipos = np.asarray(ipos, dtype=float)
    body.inertia = np.asarray(inertia, dtype=float)
    body.explicitinertial = True


def geom(body, name: str, gtype, size, material: str, pos=(0, 0, 0), quat=None, fromto=None, group: int = 0):
    g = body.add_geom(name=name, type=gtype, size=list(size) + [0.0] * (3 - len(size)))
    if fromto is not None:
        g.fromto = np.asarray(fromto, dtype=float)
    else:
        g.pos = np.asarray(pos, dtype=float)
        if quat is not None:
            g.quat = np.asarray(quat, dtype=float)
    g.material = material
    g.contype = 0
    g.conaffinity = 0
    g.group = group
    g.mass = 0.0  # inertia is explicit on every body
    return g


QUAT_Y_TO_Z = mat2quat(np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]]))  # rotates local z onto +y


def hinge(body, name: str, axis, damping: float, armature: float = 0.0, limit: float | None = None, solref=None):
    j = body.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=np.asarray(axis, dtype=float))
    j.damping = poly(damping)
    j.armature = float(armature)
    if limit is not None:
        j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        j.range = np.array([-limit, limit])
        if solref is not None:
            j.solref_limit = np.asarray(solref, dtype=float)
    else:
        j.limited = mujoco.mjtLimited.mjLIMITED_FALSE
    return j
