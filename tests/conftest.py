"""Shared pytest set-up.

MUJOCO_GL must be set before anything imports mujoco, so it is set here, at the
top of the first module pytest loads from tests/.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402


@pytest.fixture
def rng() -> np.random.Generator:
    """A fresh, fixed-seed generator for each test."""
    return np.random.default_rng(12345)
