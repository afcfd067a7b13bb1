"""Old path (kept for existing imports): moved to ``vision.extraction._edge_kernels``."""

from .extraction._edge_kernels import *  # noqa: F401,F403
