"""Argument checks used by every public constructor and function of the library.

Each check names the argument (``Owner.field`` for dataclass fields, the bare
argument name when ``owner`` is ``""``) and states the valid range, e.g.
``PlaneWall.stiffness_n_per_m must be a finite number in [0, inf) N/m, got -1``.
Numbers may be Python or numpy scalars; ``bool`` is rejected where a number is
expected (``True`` is not a length). Wrong types raise ``TypeError``, values out
of range ``ValueError``; both name the argument.
"""

from __future__ import annotations

import math

import numpy as np


def _label(owner: str, name: str) -> str:
    return f"{owner}.{name}" if owner else name


def is_number(value) -> bool:
    """A real Python or numpy scalar that is not a bool."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def scalar(owner: str, name: str, value, *, lo: float = -math.inf, hi: float = math.inf,
           lo_open: bool = False, hi_open: bool = False, unit: str = "", allow_inf: bool = False) -> float:
    """``value`` as a float in the interval ``lo .. hi`` (open or closed ends), else ``ValueError``
    (``TypeError`` when it is not a real number)."""
    if not is_number(value):
        raise TypeError(f"{_label(owner, name)} must be a real number, got {value!r} ({type(value).__name__})")
    v = float(value)
    finite_ok = math.isfinite(v) or (allow_inf and not math.isnan(v))
    in_range = finite_ok and (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
    if not in_range:
        left = ("(" if lo_open or not math.isfinite(lo) else "[") + (f"{lo:g}" if math.isfinite(lo) else "-inf")
        right = (f"{hi:g}" if math.isfinite(hi) else "inf") + (")" if hi_open or not math.isfinite(hi) else "]")
        kind = "a number" if allow_inf else "a finite number"
        u = f" {unit}" if unit else ""
        raise ValueError(f"{_label(owner, name)} must be {kind} in {left}, {right}{u}, got {value!r}")
    return v


def integer(owner: str, name: str, value, *, lo: int | None = None, hi: int | None = None) -> int:
    """``value`` as an int in ``[lo, hi]`` (Python or numpy integer, or a float with an integral value)."""
    ok = is_number(value) and math.isfinite(float(value)) and float(value) == int(value)
    if not ok:
        raise TypeError(f"{_label(owner, name)} must be an integer, got {value!r}")
    v = int(value)
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        rng = f"[{lo if lo is not None else '-inf'}, {hi if hi is not None else 'inf'}]"
        raise ValueError(f"{_label(owner, name)} must be an integer in {rng}, got {value!r}")
    return v


def boolean(owner: str, name: str, value) -> bool:
    """``value`` as a bool: only ``True``/``False`` (and numpy bools); ``"no"`` or ``0`` are refused."""
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{_label(owner, name)} must be True or False, got {value!r}")
    return bool(value)


def choice(owner: str, name: str, value, options) -> object:
    """``value`` if it is one of ``options``, else ``ValueError`` listing them."""
    try:
        ok = bool(value in options)
    except (TypeError, ValueError):  # unhashable, or an array (ambiguous truth value)
        ok = False
    if not ok:
        raise ValueError(f"{_label(owner, name)} must be one of {tuple(options)}, got {value!r}")
    return value


def size_pair(owner: str, name: str, value, *, lo: int = 1, hi: int = 2 ** 31 - 1) -> tuple[int, int]:
    """A (width, height) pair of integers in ``[lo, hi]`` (pixels)."""
    try:
        w, h = value
    except (TypeError, ValueError):
        raise ValueError(f"{_label(owner, name)} must be (width, height) integers in [{lo}, {hi}] px, "
                         f"got {value!r}") from None
    try:
        return integer(owner, name, w, lo=lo, hi=hi), integer(owner, name, h, lo=lo, hi=hi)
    except (TypeError, ValueError):
        raise ValueError(f"{_label(owner, name)} must be (width, height) integers in [{lo}, {hi}] px, "
                         f"got {value!r}") from None


def interval(owner: str, name: str, value, lo: float, hi: float, unit: str = "") -> tuple[float, float]:
    """A ``(low, high)`` pair of finite numbers with ``lo <= low <= high <= hi``, else ``ValueError``
    naming ``name`` and the valid range."""
    try:
        a, b = value
        a, b = scalar(owner, name, a, lo=lo, hi=hi, unit=unit), scalar(owner, name, b, lo=lo, hi=hi, unit=unit)
    except (TypeError, ValueError):
        a = b = None
    if a is None or a > b:
        raise ValueError(f"{_label(owner, name)} must be (low, high) with {lo:g} <= low <= high <= {hi:g} {unit}, "
                         f"got {value!r}") from None
    return a, b


def nonneg(owner: str, name: str, value, unit: str = "") -> float:
    """A finite number >= 0."""
    return scalar(owner, name, value, lo=0.0, unit=unit)


def positive(owner: str, name: str, value, unit: str = "") -> float:
    """A finite number > 0."""
    return scalar(owner, name, value, lo=0.0, lo_open=True, unit=unit)


def real_array(value) -> np.ndarray | None:
    """``value`` as a float64 array when it holds only real numbers (Python or numpy ints and floats),
    else None: bools, complex numbers (whose imaginary part a cast would drop), strings and objects."""
    try:
        raw = value if isinstance(value, np.ndarray) else np.asarray(value)
    except (TypeError, ValueError):
        return None
    if raw.dtype.kind not in "fiu":
        return None
    return raw.astype(np.float64, copy=False)


def vec3(owner: str, name: str, value, unit: str = "", *, unit_norm: bool = False,
         nonneg_entries: bool = False, positive_entries: bool = False) -> tuple[float, float, float]:
    """Three finite floats as a tuple; optionally normalised (non-zero required) or sign-checked."""
    a = real_array(value)
    a = np.array([]) if a is None else a.reshape(-1)
    u = f" ({unit})" if unit else ""
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{_label(owner, name)} must be 3 finite numbers{u}, got {value!r}")
    if positive_entries and not np.all(a > 0.0):
        raise ValueError(f"{_label(owner, name)} entries must all be > 0{u}, got {value!r}")
    if nonneg_entries and not np.all(a >= 0.0):
        raise ValueError(f"{_label(owner, name)} entries must all be >= 0{u}, got {value!r}")
    if unit_norm:
        n = float(np.linalg.norm(a))
        if not n > 1e-12:
            raise ValueError(f"{_label(owner, name)} must be a non-zero direction (norm > 1e-12), got {value!r}")
        a = a / n
    return (float(a[0]), float(a[1]), float(a[2]))


def rotation(owner: str, name: str, value) -> tuple[tuple[float, ...], ...]:
    """A 3x3 rotation matrix (orthonormal within 1e-6, det +1) as a tuple of row tuples."""
    r = real_array(value)
    r = np.zeros((0,)) if r is None else r
    if r.shape != (3, 3) or not np.all(np.isfinite(r)) or np.abs(r.T @ r - np.eye(3)).max() > 1e-6 \
            or np.linalg.det(r) < 0.0:
        raise ValueError(f"{_label(owner, name)} must be a 3x3 rotation matrix (orthonormal within 1e-6, det +1)")
    return tuple(tuple(float(x) for x in row) for row in r)
