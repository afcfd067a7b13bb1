"""Optional parts of ``mepam_env`` that benchmark modes check for before using them."""

from __future__ import annotations

import importlib.util


def has_image_extraction() -> bool:
    """True when ``mepam_env.vision.extraction`` (needed by pose_source='vision_image') exists."""
    return importlib.util.find_spec("mepam_env.vision.extraction") is not None
