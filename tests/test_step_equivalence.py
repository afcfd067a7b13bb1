"""The optimised step path against the unoptimised one it replaced, bit for bit.

``ReferenceEnv`` below is ``MEPaMHapticEnv.step`` as it was before the compiled step path (the
controller's ``begin`` and ``torques`` one by one, the Python ``VirtualEnv.wrench`` at X_hat and at
the true state, the profile's Python ``command`` (``Scenario.apply_python``), the user-port energy in
numpy (``UserPortEnergy.sample_python``), ``RewardConfig.terms``, ``_termination`` every step, the
action clipped, the observation and ``info`` assembled with numpy): the oracle.
Seeded runs of the env and of the oracle, with the same actions, must give identical observations,
rewards, episode ends and ``info`` values (every key, in the same order). No tolerance is needed:
the kernels repeat the Python operations in order without fast-math; the one matrix product (the
spring's ``R R_a^T``) goes to BLAS in both paths (numba and numpy load the same OpenBLAS here; on a
machine where they differ, the spring rows would agree to ~1e-16 relative instead).

Both paths read velocities through ``sim._kernels.object_velocity`` (``MjData.cvel``, in the hand
forces, the user-port sample and ``Physics.step_state``); its oracle is MuJoCo's own
``mj_objectVelocity``, in ``tests/test_sim_kernels.py``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mepam_env.env import MEPaMHapticEnv
from mepam_env.env.observations import (PLUCKER_HIGH, PLUCKER_LOW, PLUCKER_OFFSETS, PROPRIO_START, STATE_HIGH,
                                        STATE_LOW, STATE_SIZE, STATE_SLICES)
from mepam_env.env._kernels import fill_plucker_obs
from mepam_env.env.info import build_info
from mepam_env.haptics import (Box, Composite, PlaneWall, Sphere, Spring, ViscousField, VirtualEnv, list_profiles,
                               list_virtual_envs, make_virtual_env)
from mepam_env.haptics import HOME_CENTROID_M, HOME_ROTATION
from mepam_env.haptics._kernels import venv_wrench
from mepam_env.haptics.virtual_env import compile_virtual_env
from mepam_env.kinematics.home import home_pose
from mepam_env.pose import rotation_angle_rad
from mepam_env.vision.so3 import exp_rotation


class ReferenceEnv(MEPaMHapticEnv):
    """The unoptimised step path (the oracle of this file)."""

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed, options=options)
        truth = self.physics.platform_pose()
        info = self._ref_info(truth, self.physics.felt_wrench(), np.zeros(6), None, {}, [], 0, False)
        if self.info_mode == "full":
            info["device"] = self.device.summary()
        return self._ref_observation(truth), info

    def step(self, action):
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(6), -1.0, 1.0)
        n_clipped = int(np.sum(np.abs(np.asarray(action, dtype=np.float64)) > 1.0))
        self._action[:] = a
        phys, src, ctrl = self.sim.physics, self.source, self.controller
        q, qd = phys.actuator_state_view()
        q = self.device.read(q)
        b_hat = src.vertices
        twist = ctrl.begin(q, qd, b_hat)
        venv = self.scenario.venv
        fd = venv.wrench(ctrl.centroid_hat, twist[:3], src.rotation, twist[3:])
        self._wrench_desired[:] = fd
        scaled = a * self.action_scale
        wc = self._wrench_commanded
        if self.action_mode == "residual":
            if self.residual_gate == "contact" and not fd.any():  # free motion: the residual at its fraction
                if self.residual_free_fraction == 0.0:
                    scaled[:] = 0.0
                else:
                    scaled *= self.residual_free_fraction
            np.add(fd, scaled, out=wc)
            out = ctrl.torques(q, b_hat, wc)
        elif self.action_mode == "wrench":
            wc[:] = scaled
            out = ctrl.torques(q, b_hat, wc)
        else:
            out = ctrl.torques(q, b_hat, None, scaled, gravity=False)
        self.scenario.apply_python(self._t, self.sim)  # the profile's Python command
        for _ in range(self.n_substeps):  # the user-port energy samples every physics step (port_energy.py)
            self.sim.step_clipped(out.tau_nm, 1)
            self.user_port.sample_python(phys.user_port_sample(self.user_port.sample_buffer))
        self._t += self.dt
        self._steps += 1
        self._last_action[:] = a
        diverged = phys.diverged()
        if diverged:
            phys.clear_warnings()
            self.sim.set_pose(home_pose(self.params))
        truth = phys.platform_pose()
        src.update(self._t, truth, self.device.read(phys.encoder_angles_view()), self.sim)
        self._capture_image()
        c = self._cfg
        twist_true, felt, centroid = np.zeros(6), np.zeros(6), np.zeros(3)
        flags, ep, er = phys.step_state(src.vertices, src.rotation, self._home_centroid, c["workspace_radius_m"],
                                        self._cos_max_tilt, twist_true, felt, centroid)
        ideal = venv.wrench(centroid, twist_true[:3], truth.rotation, twist_true[3:])
        terms = self.reward_config.terms(felt, ideal, a)
        reasons = self._termination(truth, diverged, flags)
        terminated = bool(reasons)
        truncated = (not terminated) and self._steps >= self.max_steps
        self._episode_over = terminated or truncated
        obs = self._ref_observation(truth)
        info = self._ref_info(truth, felt, ideal, out, terms, reasons, n_clipped, diverged, ep, er)
        return obs, terms["reward"], terminated, truncated, info

    def _ref_observation(self, truth):
        if self.obs_mode == "state":
            o = np.empty(STATE_SIZE, np.float32)
            q, qd = self.physics.actuator_state()
            s = STATE_SLICES
            o[s["q"]], o[s["qd"]] = q, qd
            o[s["position"]] = truth.position
            o[s["rotation"]] = truth.rotation[:, :2].T.reshape(6)
            o[s["twist"]] = self.physics.centroid_twist()
            o[s["hand_offset"]] = self.physics.hand_offset()
            o[s["wrench_desired"]], o[s["last_action"]] = self._wrench_desired, self._last_action
            return np.clip(o, STATE_LOW, STATE_HIGH, out=o)
        o = np.zeros(len(PLUCKER_LOW), np.float32)
        src = self.source
        q, qd = self.physics.actuator_state()
        fill_plucker_obs(o, src.plucker, q, qd, src.vertices, src.rotation, self.controller.twist_hat,
                         self._wrench_desired, self._last_action, src.ok, src.age_s, PLUCKER_OFFSETS, PLUCKER_LOW,
                         PLUCKER_HIGH)
        if self.obs_mode == "image":
            return {"image": self._image.copy(), "proprio": o[PROPRIO_START:].copy()}
        return o

    def _ref_info(self, truth, felt, ideal, out, terms, reasons, n_clipped, diverged, ep=None, er=None):
        src = self.source
        est = src.pose()
        if ep is None:
            ep, er = float(np.linalg.norm(est.position - truth.position)), rotation_angle_rad(est.rotation,
                                                                                                truth.rotation)
        common = {
            "estimation_error_m": ep, "estimation_error_rad": er, "estimate_ok": bool(src.ok),
            "wrench_desired": self._wrench_desired.copy(), "wrench_commanded": self._wrench_commanded.copy(),
            "wrench_ideal": np.asarray(ideal, dtype=np.float64), "wrench_felt": felt,
            "torques": out.tau_nm.copy() if out is not None else np.zeros(6),
            "saturation": self.controller.n_saturated / 6.0 if out is not None else 0.0,
            "action_clipped": n_clipped, "time_s": self._t, "physics_diverged": diverged,
            "task_id": self._task_id, "profile_id": self._profile_id, "device_id": self.device.device_code,
            "energy_user_port_j": self.user_port.energy_j, "energy_created_user_port_j": self.user_port.created_j,
            "passivity_damping": 0.0, "passivity_energy_j": 0.0,  # passivity_control="none"
        }
        return build_info(self.info_mode, truth, est, common, terms, self.scenario.task_name,
                          self.scenario.profile_name, reasons)


# ---- comparison ------------------------------------------------------------------------

def _same(a, b, where: str) -> None:
    if isinstance(a, dict):
        assert isinstance(b, dict) and list(a) == list(b), f"{where}: keys {list(a)} != {list(b)}"
        for k in a:
            _same(a[k], b[k], f"{where}[{k!r}]")
    elif hasattr(a, "position") and hasattr(a, "rotation"):  # Pose
        _same(a.position, b.position, where + ".position")
        _same(a.rotation, b.rotation, where + ".rotation")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape, where
        assert np.array_equal(a.view(np.uint8), b.view(np.uint8)), f"{where}: {a} != {b} (max |diff| " \
                                                                   f"{np.max(np.abs(a - b))})"
    elif isinstance(a, float):
        assert isinstance(b, float) and (a == b or (math.isnan(a) and math.isnan(b))), f"{where}: {a!r} != {b!r}"
        assert math.copysign(1.0, a) == math.copysign(1.0, b), f"{where}: sign of zero {a!r} {b!r}"
    else:
        assert type(a) is type(b) and a == b, f"{where}: {a!r} != {b!r}"


def run_pair(steps: int, seed: int = 3, task=None, episode_length_s: float = 0.25, **kwargs) -> dict:
    """Step the env and the oracle side by side with the same seeded actions (entries up to 1.3, so
    some are clipped), resetting both with the same seed whenever an episode ends; returns counts."""
    kw = dict(task=tuple(list_virtual_envs()) if task is None else task, profile=tuple(list_profiles()),
              episode_length_s=episode_length_s, **kwargs)
    fast, ref = MEPaMHapticEnv(**kw), ReferenceEnv(**kw)
    rng = np.random.default_rng(seed)
    counts = {"episodes": 0, "tasks": set(), "contact_steps": 0, "clipped": 0, "terminated": 0}
    done = True
    try:
        for n in range(steps):
            if done:
                s = int(rng.integers(2**31))
                for a, b, what in zip(fast.reset(seed=s), ref.reset(seed=s), ("obs", "info")):
                    _same(a, b, f"reset before step {n}: {what}")
                counts["episodes"] += 1
                counts["tasks"].add(fast.scenario.task_name)
            action = rng.uniform(-1.3, 1.3, 6).astype(np.float32)
            out_f, out_r = fast.step(action), ref.step(action)
            for name, a, b in zip(("obs", "reward", "terminated", "truncated", "info"), out_f, out_r):
                _same(a, b, f"step {n} {name}")
            info = out_f[4]
            counts["contact_steps"] += bool(np.any(info["wrench_ideal"] != 0.0))
            counts["clipped"] += info["action_clipped"] > 0
            counts["terminated"] += out_f[2]
            done = out_f[2] or out_f[3]
    finally:
        fast.close()
        ref.close()
    return counts


SOURCES = ("vision", "oracle", "encoder", "vision_fused")
LONG_RUN = ("vision", "plucker")
"""The default configuration runs 1,500 steps (6 episodes of 0.25 s); the others 400 (4 of 0.1 s),
to keep this file's run time down (two envs step side by side)."""


@pytest.mark.parametrize("obs_mode", ["plucker", "state"])
@pytest.mark.parametrize("pose_source", SOURCES)
def test_seeded_run_matches_the_unoptimised_path(pose_source, obs_mode):
    long = (pose_source, obs_mode) == LONG_RUN
    c = run_pair(1500 if long else 400, episode_length_s=0.25 if long else 0.1, pose_source=pose_source,
                 obs_mode=obs_mode)
    assert c["episodes"] >= (6 if long else 4)  # resets and truncations are compared too
    assert len(c["tasks"]) >= 2 and c["contact_steps"] > 50 and c["clipped"] > 250  # the paths were exercised


class _Ceiling(VirtualEnv):
    """A user's environment (no compiled form): the env must fall back to its Python wrench."""

    def _wrench(self, p, v, rotation, w):
        d = p[2] - 0.185
        return (0.0, 0.0, -3000.0 * d, 0.0, 0.0, 0.0) if d > 0.0 else (0.0,) * 6


@pytest.mark.parametrize("kwargs", [
    dict(action_mode="torque"),
    dict(action_mode="wrench", residual_gate="contact"),
    dict(residual_gate="contact", info_mode="scalars"),
    dict(residual_gate="contact", residual_free_fraction=0.3),
    dict(device_errors="typical", pose_source="encoder"),
    dict(task=(Composite((make_virtual_env("wall"), make_virtual_env("spring"))),
               Box(inside=True, half_extents_m=(0.004, 0.004, 0.004)), Sphere(inside=True, radius_m=0.003),
               _Ceiling() + ViscousField(), _Ceiling())),
], ids=["torque", "wrench-gate", "gate-scalars", "gate-free-fraction", "device-errors", "composites-cavities-custom"])
def test_other_modes_match_the_unoptimised_path(kwargs):
    c = run_pair(300, seed=5, episode_length_s=0.05, **{"pose_source": "oracle", **kwargs})
    assert c["episodes"] >= 6 and c["contact_steps"] > 20


# ---- the compiled virtual environments against their Python wrench -------------------------

def _states(rng, n):
    for k in range(n):
        p = HOME_CENTROID_M + rng.normal(0.0, 0.03, 3)
        axis = rng.normal(size=3)
        angle = rng.uniform(0.0, math.pi) if k % 10 else math.pi - rng.uniform(0.0, 1e-7)  # near pi: other branch
        rot = exp_rotation(axis / np.linalg.norm(axis) * angle) @ HOME_ROTATION
        yield p, rng.normal(0.0, 0.3, 3), rot, rng.normal(0.0, 2.0, 3)


ENVS = [make_virtual_env(n) for n in list_virtual_envs()] + [
    PlaneWall(point_m=tuple(HOME_CENTROID_M + (0.01, 0.0, 0.0)), normal=(-0.6, 0.0, 0.8)), Sphere(inside=True, radius_m=0.01),
    Box(inside=True, half_extents_m=(0.005, 0.01, 0.02)), Box(rotation=HOME_ROTATION),
    Spring(rotational_stiffness_nm_per_rad=0.0), make_virtual_env("wall") + make_virtual_env("spring"),
    Composite((Box(), Sphere(), ViscousField())), Composite(()),
]


@pytest.mark.parametrize("env", ENVS, ids=lambda e: type(e).__name__)
def test_compiled_wrench_is_the_python_wrench(env):
    c = compile_virtual_env(env)
    assert c is not None and c.source is env
    rng = np.random.default_rng(11)
    out = np.empty(6)
    nonzero = 0
    for p, v, rot, w in _states(rng, 2000):
        ref = env.wrench(p, v, rot, w)
        venv_wrench(c.kinds, c.prm, c.composite, p, v, rot, True, w, out)
        assert np.array_equal(ref.view(np.uint64), out.view(np.uint64)), (type(env).__name__, p, v, ref, out)
        nonzero += bool(ref.any())
        if rng.random() < 0.05:  # the public wrapper, also without rotation and spin
            assert np.array_equal(c.wrench(p, v, rot, w), ref)
            assert np.array_equal(c.wrench(p, v), env.wrench(p, v))
    if not isinstance(env, Composite) or env.parts:
        assert nonzero > 50 or type(env).__name__ == "FreeSpace"


def test_user_environments_have_no_compiled_form():
    assert compile_virtual_env(_Ceiling()) is None
    assert compile_virtual_env(Composite((make_virtual_env("wall"), _Ceiling()))) is None


def test_a_pickled_env_continues_with_identical_outputs():
    """The step path's buffers survive pickling: a clone continues with the same obs, reward and info."""
    import pickle

    env = MEPaMHapticEnv(task="spring", profile="sine")
    env.reset(seed=2)
    rng = np.random.default_rng(0)
    for _ in range(40):
        env.step(rng.uniform(-1.0, 1.0, 6).astype(np.float32))
    clone = pickle.loads(pickle.dumps(env))
    contact = 0
    for n in range(60):
        a = rng.uniform(-1.0, 1.0, 6).astype(np.float32)
        out_a, out_b = env.step(a), clone.step(a)
        for name, x, y in zip(("obs", "reward", "terminated", "truncated", "info"), out_a, out_b):
            _same(x, y, f"step {n} {name}")
        contact += bool(out_a[4]["wrench_ideal"].any())
    env.close()
    clone.close()
    assert contact == 60  # the spring acts everywhere: the wrench buffers carried non-zero values


# ---- the compiled profiles against their Python command ------------------------------------

def _profiles():
    from mepam_env.haptics import make_profile
    from mepam_env.haptics.profiles import Chirp, PulseTrain, PushIntoWall, Ramp, Sine, Step
    from mepam_env.haptics.profiles_ext import BandLimitedRandom, FollowPath

    rng = np.random.default_rng(4)
    out = [make_profile(n, rng=rng) for n in list_profiles() if n != "paper"]
    out += [Sine(force_n=(0.3, -2.0, 1.0), moment_nm=(0.01, 0.0, -0.02), frequency_hz=7.0, phase_rad=0.4,
                 offset_n=(0.5, 0.0, -0.25)),
            Step(t_step_s=0.0), Ramp(t_start_s=0.2, duration_s=0.3, moment_nm=(0.0, 0.1, 0.0)),
            Chirp(f0_hz=1.0, f1_hz=40.0, duration_s=1.5), PulseTrain(period_s=0.07, width_s=0.02, t_start_s=0.1),
            PushIntoWall(hold_s=0.4, ramp_s=0.3, t_start_s=0.2, direction=(0.6, 0.0, -0.8)),
            FollowPath(shape="line", t_start_s=0.3, frequency_hz=3.0),
            FollowPath(direction_u=(0.0, 0.0, 1.0), direction_v=(0.6, 0.8, 0.0), size_m=0.05),
            BandLimitedRandom(rms_moment_nm=0.05, cutoff_hz=7.0, period_s=3.0, rng=rng),
            BandLimitedRandom(cutoff_hz=1.0, period_s=5.0, rng=rng),  # 5 harmonics: numpy's short sum
            BandLimitedRandom(cutoff_hz=30.0, period_s=10.0, rng=rng)]  # 300: numpy's pairwise halves
    return out


@pytest.mark.parametrize("profile", _profiles(), ids=lambda p: type(p).__name__)
def test_compiled_profile_is_the_python_command(profile):
    from mepam_env.haptics.profile_compile import compile_profile

    c = compile_profile(profile)
    assert c is not None and c.source is profile
    offset = np.array([0.001, -0.002, 0.003])
    nonzero = 0
    for t in np.concatenate([np.arange(0.0, 2.5, 0.001), np.random.default_rng(1).uniform(0.0, 30.0, 500)]):
        cmd = profile.command(float(t))
        w, anchor, vel = c.command(float(t), offset)
        ref = np.concatenate([cmd.force_n, cmd.moment_nm])
        assert np.array_equal(ref.view(np.uint64), w.view(np.uint64)), (type(profile).__name__, t, ref, w)
        nonzero += bool(ref.any()) or cmd.anchor_m is not None
        if cmd.anchor_m is None:
            assert anchor is None
            continue
        ref_anchor = np.asarray(cmd.anchor_m) + offset
        ref_vel = np.concatenate([np.zeros(3), profile.anchor_velocity_m_s(float(t))])
        assert np.array_equal(ref_anchor.view(np.uint64), anchor.view(np.uint64)), (t, ref_anchor, anchor)
        assert np.array_equal(ref_vel.view(np.uint64), vel.view(np.uint64)), (t, ref_vel, vel)
    assert nonzero > 100


def test_user_and_replay_profiles_have_no_compiled_form():
    from mepam_env.haptics import Profile, make_profile
    from mepam_env.haptics.profile_base import HandCommand
    from mepam_env.haptics.profile_compile import compile_profile
    from mepam_env.haptics.profiles import Sine

    class Mine(Profile):
        def command(self, t_s):
            return HandCommand(np.ones(3), np.zeros(3), None)

    class MySine(Sine):  # a subclass may override command: no compiled form
        pass

    assert compile_profile(Mine()) is None and compile_profile(MySine()) is None
    assert compile_profile(make_profile("paper")) is None
