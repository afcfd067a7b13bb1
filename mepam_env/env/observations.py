"""Observation layouts of MEPaM-Haptic-v0 (one table per mode, element by element).

``plucker`` (flat float32, 62):

=======  ===================  ====================================================
index    name                 meaning (unit)
=======  ===================  ====================================================
0-20     plucker              per leg i = 1..3: axis (u (3), h_hat (3), h (m)),
                              camera frame, from the held estimate
21-26    q                    encoder angles [q1a, q1b, q2a, q2b, q3a, q3b] (rad)
27-32    qd                   encoder rates (rad/s)
33-35    position_hat         estimated B_1 in F0 (m)
36-41    rotation_hat         estimated i and j (first two columns of [i j k])
42-47    twist_hat            estimated centroid velocity (m/s), omega (rad/s), F0
48-53    wrench_desired       F_d at X_hat: force (N) at the centroid, moment (N m)
54-59    last_action          previous action, in [-1, 1]
60       estimate_ok          1 if the latest estimate succeeded, else 0
61       estimate_age         age of the held estimate (s)
=======  ===================  ====================================================

``image``: ``Dict(image=Box(0, 255, (H, W, 3), uint8), proprio=Box(41))`` where
``proprio`` is ``plucker`` without its first 21 entries (indices 21-61 above).

``state`` (flat float32, 42), ground truth: q (6), qd (6), position (3), i and j
(6), centroid twist (6), hand offset from the handle (3, m, platform frame),
wrench_desired (6), last_action (6).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

_PL = (1.0,) * 6 + (2.0,)  # u, h_hat (unit), h (m)
_TW = (10.0,) * 3 + (100.0,) * 3  # m/s, rad/s
_WR = (1e4,) * 3 + (1e3,) * 3  # N, N m
PLUCKER_FIELDS = (  # (name, size, bound): observations are clipped to [-bound, bound]
    ("plucker", 21, _PL * 3), ("q", 6, 50.0), ("qd", 6, 1e3), ("position_hat", 3, 1.0), ("rotation_hat", 6, 1.0),
    ("twist_hat", 6, _TW), ("wrench_desired", 6, _WR), ("last_action", 6, 1.0), ("estimate_ok", 1, 1.0),
    ("estimate_age", 1, 1e3),
)
STATE_FIELDS = (
    ("q", 6, 50.0), ("qd", 6, 1e3), ("position", 3, 1.0), ("rotation", 6, 1.0), ("twist", 6, _TW),
    ("hand_offset", 3, 1.0), ("wrench_desired", 6, _WR), ("last_action", 6, 1.0),
)
"""Bounds: generous physical limits (rad, rad/s, m, m/s, rad/s, N, N m, s); h >= 0 and the
estimate flag and age >= 0 are the only one-sided ones."""
OBS_MODES = ("plucker", "image", "state")


def field_slices(fields) -> dict[str, slice]:
    """name -> slice in the flat vector."""
    out, k = {}, 0
    for name, n, _ in fields:
        out[name] = slice(k, k + n)
        k += n
    return out


def field_bounds(fields) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) float32 vectors of a layout."""
    high = np.concatenate([np.broadcast_to(np.asarray(b, np.float32), n) for _, n, b in fields]).astype(np.float32)
    low = -high
    s = field_slices(fields)
    for name in ("estimate_ok", "estimate_age"):
        if name in s:
            low[s[name]] = 0.0
    if "plucker" in s:
        low[s["plucker"]][6::7] = 0.0
    return low, high


PLUCKER_SLICES = field_slices(PLUCKER_FIELDS)
STATE_SLICES = field_slices(STATE_FIELDS)
PLUCKER_LOW, PLUCKER_HIGH = field_bounds(PLUCKER_FIELDS)
STATE_LOW, STATE_HIGH = field_bounds(STATE_FIELDS)
PLUCKER_SIZE = len(PLUCKER_LOW)
PLUCKER_OFFSETS = np.array([PLUCKER_SLICES[name].start for name, _, _ in PLUCKER_FIELDS], dtype=np.int64)
"""Start index of each ``PLUCKER_FIELDS`` entry, in its order (the layout the observation kernel fills)."""
PLUCKER_OFFSETS.setflags(write=False)
STATE_OFFSETS = np.array([STATE_SLICES[name].start for name, _, _ in STATE_FIELDS], dtype=np.int64)
"""Start index of each ``STATE_FIELDS`` entry, in its order (the layout ``fill_state_obs`` fills)."""
STATE_OFFSETS.setflags(write=False)
STATE_SIZE = len(STATE_LOW)
PROPRIO_START = PLUCKER_SLICES["q"].start


def observation_space(obs_mode: str, image_size: tuple[int, int]) -> spaces.Space:
    """The space of an observation mode (``image_size`` = (width, height))."""
    if obs_mode == "plucker":
        return spaces.Box(PLUCKER_LOW, PLUCKER_HIGH, dtype=np.float32)
    if obs_mode == "state":
        return spaces.Box(STATE_LOW, STATE_HIGH, dtype=np.float32)
    if obs_mode == "image":
        w, h = image_size
        return spaces.Dict({
            "image": spaces.Box(0, 255, (h, w, 3), np.uint8),
            "proprio": spaces.Box(PLUCKER_LOW[PROPRIO_START:], PLUCKER_HIGH[PROPRIO_START:], dtype=np.float32),
        })
    raise ValueError(f"obs_mode must be one of {OBS_MODES}, got {obs_mode!r}")
