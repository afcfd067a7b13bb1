"""Old path (kept for existing imports): moved to ``vision.refine._refine_kernels``."""

from .refine._refine_kernels import *  # noqa: F401,F403
