"""Exceptions of the kinematics (all are ``ValueError`` so callers can catch one type)."""


class KinematicsError(ValueError):
    """A pose or configuration the device cannot take."""


class UnreachablePoseError(KinematicsError):
    """Inverse kinematics: the lever arms cannot reach, or a sleeve leaves its link."""


class NoAssemblyModeError(KinematicsError):
    """Forward kinematics: no real assembly mode with valid sliding lengths."""


class SingularityError(KinematicsError):
    """The Jacobian is (near) singular: cond(J_P) or cond(J_S) above the threshold."""
