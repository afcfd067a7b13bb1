"""Parameter checks shared by the haptics modules (clear ``ValueError`` messages).

Every check names the field as ``Owner.field`` and states the valid range, e.g.
``PlaneWall.stiffness_n_per_m must be a finite number >= 0 (N/m), got -1``.
"""

from __future__ import annotations

import math

import numpy as np


def scalar(owner: str, name: str, value, *, lo: float = -math.inf, hi: float = math.inf,
           lo_open: bool = False, hi_open: bool = False, unit: str = "", allow_inf: bool = False) -> float:
    """``value`` as a float in the interval ``lo .. hi`` (open or closed ends), else ``ValueError``."""
    ok_type = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    v = float(value) if ok_type else math.nan
    finite_ok = math.isfinite(v) or (allow_inf and not math.isnan(v))
    in_range = finite_ok and (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
    if not in_range:
        left = ("(" if lo_open else "[") + (f"{lo:g}" if math.isfinite(lo) else "-inf")
        right = (f"{hi:g}" if math.isfinite(hi) else "inf") + (")" if hi_open else "]")
        kind = "a number" if allow_inf else "a finite number"
        u = f" {unit}" if unit else ""
        raise ValueError(f"{owner}.{name} must be {kind} in {left}, {right}{u}, got {value!r}")
    return v


def nonneg(owner: str, name: str, value, unit: str = "") -> float:
    """A finite number >= 0."""
    return scalar(owner, name, value, lo=0.0, unit=unit)


def positive(owner: str, name: str, value, unit: str = "") -> float:
    """A finite number > 0."""
    return scalar(owner, name, value, lo=0.0, lo_open=True, unit=unit)


def vec3(owner: str, name: str, value, unit: str = "", *, unit_norm: bool = False,
         nonneg_entries: bool = False, positive_entries: bool = False) -> tuple[float, float, float]:
    """Three finite floats as a tuple; optionally normalised (non-zero required) or sign-checked."""
    try:
        a = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        a = np.array([])
    u = f" ({unit})" if unit else ""
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{owner}.{name} must be 3 finite numbers{u}, got {value!r}")
    if positive_entries and not np.all(a > 0.0):
        raise ValueError(f"{owner}.{name} entries must all be > 0{u}, got {value!r}")
    if nonneg_entries and not np.all(a >= 0.0):
        raise ValueError(f"{owner}.{name} entries must all be >= 0{u}, got {value!r}")
    if unit_norm:
        n = float(np.linalg.norm(a))
        if not n > 1e-12:
            raise ValueError(f"{owner}.{name} must be a non-zero direction (norm > 1e-12), got {value!r}")
        a = a / n
    return (float(a[0]), float(a[1]), float(a[2]))


def rotation(owner: str, name: str, value) -> tuple[tuple[float, ...], ...]:
    """A 3x3 rotation matrix (orthonormal within 1e-6, det +1) as a tuple of row tuples."""
    try:
        r = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        r = np.zeros((0,))
    if r.shape != (3, 3) or not np.all(np.isfinite(r)) or np.abs(r.T @ r - np.eye(3)).max() > 1e-6 \
            or np.linalg.det(r) < 0.0:
        raise ValueError(f"{owner}.{name} must be a 3x3 rotation matrix (orthonormal within 1e-6, det +1)")
    return tuple(tuple(float(x) for x in row) for row in r)
