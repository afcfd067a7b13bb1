"""The motor encoders of a true device: what the controller reads instead of the true motor angles.

``reading = step * round((q_true + offset) / step)``, ``step = 2 pi / counts_per_rev`` (the
reading is the centre of the count's interval, so the quantisation error is uniform in
``+-step / 2``, zero mean); ``counts_per_rev = 0`` means unquantised. Velocities are not
quantised (a real drive differentiates the counts; the control loop uses MuJoCo's rates).
"""

from __future__ import annotations

import math

import numpy as np

from .errors import TrueDevice


class Encoders:
    """Readings of the six encoders of ``device`` (None: ideal encoders, reading = q)."""

    def __init__(self, device: TrueDevice | None = None) -> None:
        self.device = device
        if device is None:
            self.offsets = np.zeros(6)
            self.step_rad = 0.0
        else:
            self.offsets = np.array(device.encoder_offsets_rad, dtype=np.float64)
            n = device.encoder_counts_per_rev
            self.step_rad = 2.0 * math.pi / n if n else 0.0
        self.ideal = not self.offsets.any() and self.step_rad == 0.0
        self._out = np.zeros(6)

    def read(self, q_true, out: np.ndarray | None = None) -> np.ndarray:
        """Encoder readings (6,) of the true motor angles (rad); ``out`` is reused when given."""
        o = self._out if out is None else out
        np.add(q_true, self.offsets, out=o)
        if self.step_rad:
            np.multiply(np.round(o / self.step_rad), self.step_rad, out=o)
        return o
