"""Constant-velocity error-state Kalman filter on the platform pose (was ``vision.filtering``).

Nominal state: B_1's position p and velocity v, the rotation R (F4 in F0) and the
angular velocity omega, all in F0, so ``(v, omega)`` is the twist of
``kinematics.velocity``. Motion model: ``p += v dt``, ``R <- Exp(omega dt) R``,
v and omega constant, driven by white linear and angular acceleration of power
spectral densities ``accel_psd`` (m^2 s^-3) and ``angular_accel_psd`` (rad^2 s^-3).

Error state (12): ``(dp, dv, dtheta, domega)`` with ``R = Exp(dtheta) R_hat`` (world-
frame, multiplicative), the same parametrisation as the covariances of
``vision.refine`` and ``vision.refine.uncertainty``. Propagation:
``dtheta <- Exp(omega dt) dtheta + dt J_l(omega dt) domega``. A pose measurement
``(p_m, R_m)`` gives the innovation ``(p_m - p, Log(R_m R^T))`` with ``H = [I 0 0 0; 0 0 I 0]``;
the update is injected into the nominal state (Joseph-form covariance).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..kinematics import _kernels as KK
from ..kinematics.errors import NoAssemblyModeError, SingularityError
from ..kinematics.forward import forward_kinematics
from ..kinematics.velocity import MAX_CONDITION
from ..params import DEFAULT_PARAMS, MEPaMParams
from ..pose import Pose
from ..vision._la_kernels import cholesky_inplace, cholesky_solve, exp_so3, log_so3
from ..vision.so3 import exp_rotation, log_rotation  # noqa: F401 (re-exported: old vision.filtering API)

_POSE_IDX = (0, 1, 2, 6, 7, 8)
"""Error-state entries measured by a pose: dp and dtheta (H selects them)."""
OK, GATED, BAD_COVARIANCE = 0, 1, 2


@njit(cache=True)
def _predict(x, v, r, w, p, dt, qa, qw):
    """In place: nominal state and covariance ``F P F^T + Q`` over dt (see module docstring)."""
    phi = w * dt
    rw = np.empty((3, 3))
    exp_so3(phi, rw)
    th = math.sqrt(phi[0] ** 2 + phi[1] ** 2 + phi[2] ** 2)  # J_l(phi) = I + a K + b K^2
    a, b = (0.5, 1.0 / 6.0) if th < 1e-6 else ((1.0 - math.cos(th)) / th**2, (th - math.sin(th)) / th**3)
    k = np.array([[0.0, -phi[2], phi[1]], [phi[2], 0.0, -phi[0]], [-phi[1], phi[0], 0.0]])
    f = np.eye(12)
    f[6:9, 9:12] = dt * (np.eye(3) + a * k + b * (k @ k))
    f[6:9, 6:9] = rw
    for i in range(3):
        f[i, 3 + i] = dt
        x[i] += v[i] * dt
    r[:, :] = rw @ r
    fp = f @ p
    p[:, :] = fp @ f.T
    for i0, psd in ((0, qa), (6, qw)):
        for i in range(3):
            p[i0 + i, i0 + i] += psd * dt**3 / 3.0
            p[i0 + i, i0 + 3 + i] += psd * dt**2 / 2.0
            p[i0 + 3 + i, i0 + i] += psd * dt**2 / 2.0
            p[i0 + 3 + i, i0 + 3 + i] += psd * dt


@njit(cache=True)
def _update(x, v, r, w, p, z_pos, z_rot, rm, gate):
    """In place: fuse the pose measurement (z_pos, z_rot) of covariance rm (see module
    docstring). Returns OK, GATED (chi^2 above ``gate`` > 0; nothing changed) or BAD_COVARIANCE."""
    lf = rm.copy()
    if not cholesky_inplace(lf):
        return BAD_COVARIANCE
    y = np.empty(6)
    lg = np.empty(3)
    log_so3(z_rot @ r.T, lg)
    for k in range(3):
        y[k] = z_pos[k] - x[k]
        y[3 + k] = lg[k]
    for a in range(6):
        for b in range(6):
            lf[a, b] = p[_POSE_IDX[a], _POSE_IDX[b]] + rm[a, b]
    if not cholesky_inplace(lf):
        return BAD_COVARIANCE
    tmp = np.empty(6)
    cholesky_solve(lf, y, tmp)
    if gate > 0.0 and y @ tmp > gate:
        return GATED
    gain = np.empty((12, 6))  # K = P H^T S^{-1}, row by row (S symmetric)
    row = np.empty(6)
    for i in range(12):
        for a in range(6):
            row[a] = p[i, _POSE_IDX[a]]
        cholesky_solve(lf, row, tmp)
        gain[i, :] = tmp
    dx = gain @ y
    ex = np.empty((3, 3))
    exp_so3(dx[6:9], ex)
    r[:, :] = ex @ r
    for k in range(3):
        x[k] += dx[k]
        v[k] += dx[3 + k]
        w[k] += dx[9 + k]
    a_mat = np.eye(12)  # Joseph form: (I - K H) P (I - K H)^T + K rm K^T
    for i in range(12):
        for a in range(6):
            a_mat[i, _POSE_IDX[a]] -= gain[i, a]
    p[:, :] = a_mat @ p @ a_mat.T + gain @ rm @ gain.T
    for i in range(12):
        for j in range(i + 1, 12):
            p[i, j] = p[j, i] = 0.5 * (p[i, j] + p[j, i])
    return OK


def _positive(name: str, value, allow_zero: bool = False) -> float:
    v = float(value) if isinstance(value, (int, float, np.floating)) else math.nan
    if not (math.isfinite(v) and (v >= 0.0 if allow_zero else v > 0.0)):
        raise ValueError(f"{name} must be a finite number {'>=' if allow_zero else '>'} 0, got {value!r}")
    return v


def _covariance(name: str, cov, n: int) -> np.ndarray:
    c = np.asarray(cov, dtype=float)
    if c.shape != (n, n) or not np.all(np.isfinite(c)):
        raise ValueError(f"{name} must be a finite ({n}, {n}) matrix")
    c = 0.5 * (c + c.T)
    if np.linalg.eigvalsh(c)[0] <= 0.0:
        raise ValueError(f"{name} must be positive definite")
    return c


class PoseFilter:
    """Error-state constant-velocity Kalman filter; see the module docstring.

    Args:
        accel_psd: linear acceleration PSD (m^2 s^-3): velocity random walk of
            ``sqrt(accel_psd * T)`` m/s after T seconds.
        angular_accel_psd: angular acceleration PSD (rad^2 s^-3). The defaults (1e-4, 0.5)
            suit refined estimates at ~1 px and a 100 Hz camera (agents.benchmark estimator):
            larger values follow faster motions with less smoothing; ~100x smaller ones
            smooth more but lag on 1 Hz motions.
        measurement_std: default ``(position m, orientation rad)`` std of a pose
            measurement, per axis, when ``update`` gets no covariance.
        initial_std: ``(position, velocity, orientation, angular velocity)`` std at reset.
        gate_chi2: reject measurements whose squared Mahalanobis innovation exceeds
            this (e.g. 22.46, chi^2(6) at 99.9 %); None accepts all.
    """

    def __init__(self, accel_psd: float = 1e-4, angular_accel_psd: float = 0.5,
                 measurement_std: tuple[float, float] = (3e-5, 7e-4),
                 initial_std: tuple[float, float, float, float] = (1e-3, 0.1, 1e-2, 1.0),
                 gate_chi2: float | None = None) -> None:
        self.accel_psd = _positive("accel_psd", accel_psd, allow_zero=True)
        self.angular_accel_psd = _positive("angular_accel_psd", angular_accel_psd, allow_zero=True)
        if len(measurement_std) != 2 or len(initial_std) != 4:
            raise ValueError("measurement_std must be (position, orientation) and initial_std 4 values")
        ms = [_positive("measurement_std", s) for s in measurement_std]
        self.default_measurement_cov = np.diag(np.repeat(np.square(ms), 3))
        self.initial_std = tuple(_positive("initial_std", s) for s in initial_std)
        self.gate_chi2 = None if gate_chi2 is None else _positive("gate_chi2", gate_chi2)
        self.last_accepted = True
        self._p = None

    # ---- state -----------------------------------------------------------------
    def reset(self, pose: Pose, twist=None, covariance=None) -> None:
        """Start at ``pose`` with ``twist`` (6,) ``(v, omega)`` (default zero) and a
        (12, 12) error covariance (default from ``initial_std``)."""
        if not isinstance(pose, Pose):
            raise ValueError(f"pose must be a Pose, got {type(pose).__name__}")
        tw = np.zeros(6) if twist is None else np.asarray(twist, dtype=float).reshape(-1)
        if tw.shape != (6,) or not np.all(np.isfinite(tw)):
            raise ValueError("twist must be 6 finite numbers (v m/s, omega rad/s)")
        self._x = np.array(pose.position, dtype=float)
        self._v, self._w = tw[:3].copy(), tw[3:].copy()
        self._r = np.array(pose.rotation, dtype=float)
        self._p = (np.diag(np.repeat(np.square(self.initial_std), 3)) if covariance is None
                   else _covariance("covariance", covariance, 12))
        self.last_accepted = True

    def _require(self) -> None:
        if self._p is None:
            raise RuntimeError("PoseFilter: call reset(pose) first")

    @property
    def pose(self) -> Pose:
        self._require()
        return Pose.unchecked(self._x.copy(), self._r.copy())

    @property
    def position(self) -> np.ndarray:
        """(3,) B_1 of the filtered pose (F0, m), a copy."""
        self._require()
        return self._x.copy()

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) rotation of the filtered pose, a copy."""
        self._require()
        return self._r.copy()

    @property
    def twist(self) -> np.ndarray:
        """``(v of B_1 m/s, omega rad/s)`` in F0."""
        self._require()
        return np.concatenate([self._v, self._w])

    @property
    def covariance(self) -> np.ndarray:
        """(12, 12) covariance of ``(dp, dv, dtheta, domega)``."""
        self._require()
        return self._p.copy()

    @property
    def pose_covariance(self) -> np.ndarray:
        """(6, 6) covariance of ``(dp, dtheta)``."""
        self._require()
        return self._p[np.ix_([0, 1, 2, 6, 7, 8], [0, 1, 2, 6, 7, 8])]

    # ---- filter ----------------------------------------------------------------
    def predict(self, dt_s: float) -> None:
        """Propagate the state and covariance by ``dt_s`` >= 0 s."""
        self._require()
        dt = _positive("dt_s", dt_s, allow_zero=True)
        if dt == 0.0:
            return
        _predict(self._x, self._v, self._r, self._w, self._p, dt, self.accel_psd, self.angular_accel_psd)

    def update(self, pose_measurement: Pose, covariance=None) -> bool:
        """Fuse a pose measurement with (6, 6) covariance of ``(dp, dtheta)``; returns
        False (state unchanged) when the gate rejects it."""
        self._require()
        if not isinstance(pose_measurement, Pose):
            raise ValueError(f"pose_measurement must be a Pose, got {type(pose_measurement).__name__}")
        return self.update_arrays(pose_measurement.position, pose_measurement.rotation, covariance)

    def update_arrays(self, position, rotation, covariance=None) -> bool:
        """:meth:`update` with the measured pose as arrays: B_1 (3,) and rotation (3, 3)."""
        self._require()
        if covariance is None:
            rm = self.default_measurement_cov
        else:
            rm = np.ascontiguousarray(covariance, dtype=np.float64)
            if rm.shape != (6, 6) or not np.all(np.isfinite(rm)):
                raise ValueError("covariance must be a finite (6, 6) matrix of (dp, dtheta)")
            rm = 0.5 * (rm + rm.T)
        status = _update(self._x, self._v, self._r, self._w, self._p, position, rotation, rm,
                         0.0 if self.gate_chi2 is None else self.gate_chi2)
        if status == BAD_COVARIANCE:
            raise ValueError("covariance must be positive definite (and the filter's covariance finite)")
        self.last_accepted = status == OK
        return self.last_accepted

    def step(self, measured_pose: Pose | None, dt_s: float, measurement_cov=None,
             encoder_pose: Pose | None = None, encoder_cov=None) -> Pose:
        """Predict by ``dt_s``, then fuse the camera pose (if any) and the encoders' forward
        kinematics (if any, see :func:`encoder_measurement`); returns the filtered pose."""
        self.predict(dt_s)
        if measured_pose is not None:
            self.update(measured_pose, measurement_cov)
        if encoder_pose is not None:
            self.update(encoder_pose, encoder_cov)
        return self.pose

    def extrapolate(self, dt_s: float) -> Pose:
        """The pose ``dt_s`` s ahead at constant twist (e.g. to compensate camera latency)."""
        self._require()
        dt = float(dt_s)
        if not math.isfinite(dt):
            raise ValueError(f"dt_s must be finite, got {dt_s!r}")
        return Pose.unchecked(self._x + self._v * dt, exp_rotation(self._w * dt) @ self._r)


@njit(cache=True)
def _serial_condition(js):
    """cond(J_S) in the 2-norm: J_S is block diagonal (one 2x2 block per leg), so its singular
    values are those of the blocks, in closed form."""
    s_max = 0.0
    s_min = math.inf
    for i in range(3):
        a, b = js[2 * i, 2 * i], js[2 * i, 2 * i + 1]
        c, d = js[2 * i + 1, 2 * i], js[2 * i + 1, 2 * i + 1]
        f2 = a * a + b * b + c * c + d * d
        det = abs(a * d - b * c)
        hi = math.sqrt(0.5 * (f2 + math.sqrt(max(f2 * f2 - 4.0 * det * det, 0.0))))
        lo = det / hi if hi > 0.0 else 0.0
        s_max = max(s_max, hi)
        s_min = min(s_min, lo)
    return s_max / s_min if s_min > 0.0 else math.inf


@njit(cache=True)
def _condition_below(a, limit):
    """``cond_2(a) < limit`` for a square matrix, decided as an SVD would: with
    ``F = |a|_F |a^-1|_F``, ``cond_2 <= F <= n cond_2``, so the SVD runs only when
    ``limit <= F < n limit`` (near the limit)."""
    n = a.shape[0]
    m = a.copy()
    inv = np.eye(n)
    for col in range(n):  # Gauss-Jordan with partial pivoting
        piv = col
        for r in range(col + 1, n):
            if abs(m[r, col]) > abs(m[piv, col]):
                piv = r
        if not abs(m[piv, col]) > 0.0:
            return False
        if piv != col:
            for k in range(n):
                m[col, k], m[piv, k] = m[piv, k], m[col, k]
                inv[col, k], inv[piv, k] = inv[piv, k], inv[col, k]
        dinv = 1.0 / m[col, col]
        for k in range(n):
            m[col, k] *= dinv
            inv[col, k] *= dinv
        for r in range(n):
            if r != col:
                f = m[r, col]
                if f != 0.0:
                    for k in range(n):
                        m[r, k] -= f * m[col, k]
                        inv[r, k] -= f * inv[col, k]
    fa = 0.0
    fi = 0.0
    for r in range(n):
        for k in range(n):
            fa += a[r, k] * a[r, k]
            fi += inv[r, k] * inv[r, k]
    bound = math.sqrt(fa) * math.sqrt(fi)
    if not math.isfinite(bound):
        return False
    if bound < limit:
        return True
    if bound >= n * limit:
        return False
    sv = np.linalg.svd(a)[1]
    return sv[-1] > 0.0 and sv[0] / sv[-1] < limit


@njit(cache=True)
def _twist_covariance(q, b, g, var_q, cov_out):
    """``var_q J J^T`` (J = J_P^{-1} J_S at q with vertices b) into cov_out; False (cov_out
    untouched) when cond(J_S) or cond(J_P) is not below ``MAX_CONDITION`` (as ``kinematics.jacobian``)."""
    js = np.empty((6, 6))
    jp = np.empty((6, 6))
    KK.jacobians(q, b, g, js, jp)
    if not (_serial_condition(js) < MAX_CONDITION and _condition_below(jp, MAX_CONDITION)):
        return False
    j = np.linalg.solve(jp, js)
    cov_out[:, :] = var_q * (j @ j.T)
    return True


@njit(cache=True)
def _encoder_pose(q, g, near_b, b_out, rot_out):
    """Forward kinematics of q, the mode nearest near_b; False for non-finite q or no mode."""
    for k in range(6):
        if not math.isfinite(q[k]):
            return False
    return KK.forward_near(q, g, near_b, True, b_out, rot_out) > 0


class EncoderMeasurement:
    """The encoders as a pose sensor: forward kinematics of the actuator angles (mode nearest
    a reference) and the pose covariance ``J diag(sigma_q^2) J^T`` (J: twist per joint rate,
    DESIGN.md 4), computed by the kinematics kernels into its own buffers.

    Attributes (overwritten by :meth:`measure`): ``position`` (3,) B_1, ``rotation`` (3, 3),
    ``vertices`` (3, 3) as ``Pose.vertices`` computes them, ``covariance`` (6, 6).
    """

    def __init__(self, params: MEPaMParams | None = None, sigma_q_rad: float = 1e-4, encoder_fk=None) -> None:
        self.params = params or DEFAULT_PARAMS
        self.encoder_fk = encoder_fk  # None: nominal FK; else e.g. calibration.CalibratedEncoderFK (J stays nominal)
        self.sigma_q_rad = _positive("sigma_q_rad", sigma_q_rad)
        self._var_q = self.sigma_q_rad * self.sigma_q_rad
        self._g = self.params.geometry_vector()
        self._local = self.params.platform_vertices_local()
        self._b = np.empty((3, 3))
        self.rotation = np.eye(3)
        self.vertices = np.zeros((3, 3))
        self.covariance = np.zeros((6, 6))

    @property
    def position(self) -> np.ndarray:
        return self.vertices[0]

    def measure(self, q, near_vertices) -> int:
        """Measure at actuator angles ``q`` (6,) choosing the mode nearest ``near_vertices`` (3, 3).
        Returns ``kinematics._kernels`` OK, NO_SOLUTION (non-finite q, or no assembly mode) or SINGULAR."""
        qa = q if isinstance(q, np.ndarray) and q.dtype == np.float64 else np.asarray(q, dtype=np.float64)
        if qa.shape != (6,):
            raise ValueError(f"q must be 6 finite actuator angles in rad, got {q!r}")
        if self.encoder_fk is not None:
            if not self.encoder_fk.forward_near(qa, near_vertices, self._b, self.rotation):
                return KK.NO_SOLUTION
        elif not _encoder_pose(qa, self._g, near_vertices, self._b, self.rotation):
            return KK.NO_SOLUTION
        # the vertices exactly as Pose.vertices computes them (numpy), then J at them
        self.vertices[:] = self._b[0] + self._local @ self.rotation.T
        if not _twist_covariance(qa, self.vertices, self._g, self._var_q, self.covariance):
            return KK.SINGULAR
        return KK.OK


def encoder_measurement(q, params: MEPaMParams | None = None, sigma_q_rad: float = 1e-4,
                        near: Pose | None = None) -> tuple[Pose, np.ndarray]:
    """Pose from the actuator angles (forward kinematics, mode nearest ``near``, else the working
    mode) and its (6, 6) covariance ``J diag(sigma_q^2) J^T`` (:class:`EncoderMeasurement`).

    Raises:
        ValueError: bad ``q`` or ``sigma_q_rad``; no assembly mode; singular Jacobian.
    """
    p = params or DEFAULT_PARAMS
    qa = np.asarray(q, dtype=np.float64).reshape(-1)
    if qa.shape != (6,) or not np.all(np.isfinite(qa)):
        raise ValueError(f"q must be 6 finite actuator angles in rad, got {q!r}")
    if near is None:
        pose = forward_kinematics(qa, p)  # the working mode (k up), as the kinematics defines it
        near_b = pose.vertices(p)
    else:
        near_b = near.vertices(p)
    em = EncoderMeasurement(p, sigma_q_rad)
    status = em.measure(qa, near_b)
    if status == KK.NO_SOLUTION:
        raise NoAssemblyModeError(f"no valid assembly mode for q = {np.asarray(q)!r}")
    if status != KK.OK:
        raise SingularityError(f"singular configuration at q = {np.asarray(q)!r} (cond limit {MAX_CONDITION:g})")
    return Pose.unchecked(em.vertices[0].copy(), em.rotation.copy()), em.covariance.copy()
