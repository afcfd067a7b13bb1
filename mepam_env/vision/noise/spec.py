"""Noise-model specifications: ``"none"``, ``"paper"`` or ``("gaussian", sigma_px)``."""

from __future__ import annotations

import math


def parse_noise(noise) -> tuple[str, float]:
    """Validate a noise spec; returns ``(kind, sigma_px)``."""
    if noise is None or (isinstance(noise, str) and noise == "none"):
        return "none", 0.0
    if isinstance(noise, str) and noise == "paper":
        return "paper", 0.0
    if isinstance(noise, (tuple, list)) and len(noise) == 2 and noise[0] == "gaussian":
        sigma = float(noise[1])
        if not (math.isfinite(sigma) and sigma >= 0.0):
            raise ValueError(f"noise sigma_px must be a finite number >= 0, got {noise[1]!r}")
        return "gaussian", sigma
    raise ValueError(f'noise must be "none", "paper" or ("gaussian", sigma_px), got {noise!r}')
