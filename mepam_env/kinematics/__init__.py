"""MEPaM kinematics: inverse, forward (from A_i and from q), Jacobians, workspace."""

from .errors import KinematicsError, NoAssemblyModeError, SingularityError, UnreachablePoseError
from .forward import (
    AssemblyModes,
    assembly_modes,
    forward_kinematics,
    forward_kinematics_from_points,
    quartic_coefficients,
)
from .inverse import inverse_kinematics, leg_points, sliding_lengths
from .velocity import (
    MAX_CONDITION,
    JacobianMatrices,
    jacobian,
    jacobian_matrices,
    torques_from_wrench,
    wrench_at_b1,
)
from .home import HOME_POSE_VECTOR, home_centroid, home_pose, home_vertices
from .workspace import WorkspaceBox, sample_workspace_poses

__all__ = [
    "AssemblyModes", "HOME_POSE_VECTOR", "JacobianMatrices", "KinematicsError", "MAX_CONDITION",
    "NoAssemblyModeError", "SingularityError", "UnreachablePoseError", "WorkspaceBox", "assembly_modes",
    "forward_kinematics", "forward_kinematics_from_points", "home_centroid", "home_pose", "home_vertices", "inverse_kinematics", "jacobian",
    "jacobian_matrices", "leg_points", "quartic_coefficients", "sample_workspace_poses", "sliding_lengths",
    "torques_from_wrench", "wrench_at_b1",
]
