"""Old path (kept for existing imports): moved to ``vision.extraction.edge_fit``."""

from .extraction.edge_fit import *  # noqa: F401,F403
