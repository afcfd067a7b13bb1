"""The paper's 1-pixel noise model: each edge line clipped to the image rectangle, its two
border points rounded to whole pixels, the line rebuilt through them (zeros when not seen)."""

from __future__ import annotations

import numpy as np

from ._paper_kernels import paper_noise


def apply_paper_noise(lines, width: int, height: int) -> np.ndarray:
    """The paper's model on lines (..., 3): border points rounded to whole pixels (compiled)."""
    flat = np.ascontiguousarray(lines, dtype=np.float64).reshape(-1, 3)
    out = np.empty_like(flat)
    paper_noise(flat, float(width), float(height), out)
    return out.reshape(np.shape(lines))
