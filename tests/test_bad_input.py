"""Bad input never raises anything but ValueError / TypeError naming the argument, never gives NaN,
and gives ok=False with a reason where the API promises it (hypothesis, property-based).

``deadline=None``: numba's first-call compile exceeds hypothesis' default deadline. With ``CI``
set, the derandomized profile runs (reproducible).
"""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra import numpy as hnp  # noqa: E402

from mepam_env import MEPaMParams, Pose  # noqa: E402
from mepam_env.kinematics import forward_kinematics, inverse_kinematics  # noqa: E402
from mepam_env.kinematics.errors import KinematicsError  # noqa: E402
from mepam_env.vision import estimate_pose_from_lines, extract_leg_lines  # noqa: E402
from mepam_env.vision.camera import PinholeCamera  # noqa: E402

settings.register_profile("ci", derandomize=True, deadline=None, max_examples=60)
settings.register_profile("dev", deadline=None, max_examples=60)
settings.load_profile("ci" if os.environ.get("CI") else "dev")

ROOT = Path(__file__).resolve().parents[1]
floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
junk = st.one_of(st.none(), st.text(max_size=3), st.booleans(), floats, st.lists(floats, max_size=4),
                 st.dictionaries(st.text(max_size=2), st.integers(), max_size=2))


@given(hnp.arrays(np.float64, st.just((3, 2, 3)), elements=floats))
def test_estimate_from_any_float_lines(lines):
    est = estimate_pose_from_lines(lines)
    assert isinstance(est.reason, str) and est.reason
    if est.ok:
        assert np.all(np.isfinite(est.pose.position)) and np.all(np.isfinite(est.pose.rotation))
    else:
        assert est.pose is None and est.reason != "ok"


@given(st.one_of(junk, hnp.arrays(np.float64, hnp.array_shapes(max_dims=3, max_side=4), elements=floats)))
def test_estimate_rejects_malformed_lines(lines):
    try:
        est = estimate_pose_from_lines(lines)
    except ValueError as e:
        assert "lines" in str(e)
    else:
        assert np.shape(lines) == (3, 2, 3) and (est.ok or est.reason != "ok")


@given(hnp.arrays(np.uint8, st.sampled_from([(4, 4), (6, 8, 3), (480, 640, 2), (1, 1)])))
def test_extract_rejects_wrong_images(img):
    with pytest.raises(ValueError, match="image"):
        extract_leg_lines(img, PinholeCamera().scaled(640, 480))


@given(junk)
def test_pose_and_params_reject_junk(x):
    for build in (lambda: Pose(x, np.eye(3)), lambda: Pose(np.zeros(3), x)):
        try:
            p = build()
        except (ValueError, TypeError) as e:
            assert str(e)
        else:
            assert np.all(np.isfinite(p.position))
    try:
        MEPaMParams(leg_radius_m=x)
    except (ValueError, TypeError) as e:
        assert "leg_radius_m" in str(e)


@given(hnp.arrays(np.float64, st.just((3,)), elements=st.floats(-1.0, 1.0)),
       hnp.arrays(np.float64, st.just((3,)), elements=st.floats(-4.0, 4.0)))
def test_ik_fk_never_nan(pos, rotvec):
    from mepam_env.vision.so3 import exp_rotation

    pose = Pose(pos, exp_rotation(rotvec))
    try:
        q = inverse_kinematics(pose)
    except (KinematicsError, ValueError):
        return
    assert np.all(np.isfinite(q))
    fk = forward_kinematics(q, near=pose)
    assert np.all(np.isfinite(fk.position))


@given(st.sampled_from(["pose_source", "noise", "camera_hz", "action_mode", "max_episode_steps"]), junk)
def test_env_constructor_rejects_junk(key, value):
    import gymnasium as gym

    import mepam_env  # noqa: F401

    try:
        env = gym.make("MEPaM-Haptic-v0", **{key: value})
    except (ValueError, TypeError) as e:
        assert key in str(e) or "must" in str(e)
    else:
        env.close()


def _cli(args, cwd):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, "-m", *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("override", ["hyperparams.gamma=1.5", "hyperparams.learning_rate=-1", "no_such_key=1",
                                      "env_kwargs.camera_hz=-5", "hyperparams.n_steps=0"])
def test_train_cli_user_error_is_one_line(tmp_path, override):
    out = tmp_path / "run"
    r = _cli(["agents.train", "-c", str(ROOT / "configs" / "ppo_residual_plucker.yaml"), "--set", override,
              "--out", str(out)], tmp_path)
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and r.stderr.startswith("error: ")
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_train_cli_yaml_syntax_error(tmp_path):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("algo: ppo\n  gamma: [1,\n")
    r = _cli(["agents.train", "-c", str(cfg), "--out", str(tmp_path / "run")], tmp_path)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "YAML" in r.stderr
    assert not (tmp_path / "run").exists()


def test_train_cli_refuses_existing_run_dir(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "model.zip").write_text("x")
    r = _cli(["agents.train", "-c", str(ROOT / "configs" / "ppo_residual_plucker.yaml"), "--out", str(out)], tmp_path)
    assert r.returncode == 2 and "--overwrite" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_evaluate_cli_zero_episodes(tmp_path):
    r = _cli(["agents.evaluate", "--baseline", "zero", "--episodes", "0"], tmp_path)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "--episodes" in r.stderr


# --------------------------------------------------------------------------- jacobian, registries, step, reset
real_arrays = st.one_of(
    hnp.arrays(st.sampled_from([np.float64, np.float32, np.float16]), hnp.array_shapes(max_dims=2, max_side=7),
               elements=st.floats(-1e3, 1e3, width=16)),
    hnp.arrays(st.sampled_from([np.int64, np.int8]), hnp.array_shapes(max_dims=2, max_side=7),
               elements=st.integers(-100, 100)))
odd_arrays = hnp.arrays(st.sampled_from([np.bool_, np.complex128, np.dtype("U2"), np.dtype(object)]),
                        st.sampled_from([(6,), (3,), (6, 1)]))
anything = st.one_of(junk, real_arrays, odd_arrays, hnp.arrays(np.float64, st.just((6,)), elements=floats))


def _q_home():
    from mepam_env.kinematics import home_pose

    return inverse_kinematics(home_pose())


@given(anything, st.sampled_from(["q", "pose", "params", "check_pose"]))
def test_jacobian_rejects_junk(x, which):
    from mepam_env.kinematics import home_pose, jacobian

    args = {"q": _q_home(), "pose": home_pose(), "params": None, "check_pose": True}
    args[which] = x
    try:
        j = jacobian(args["q"], args["pose"], args["params"], args["check_pose"])
    except (ValueError, TypeError) as e:  # SingularityError / KinematicsError are ValueErrors
        assert which in str(e) or "singular" in str(e) or "assembly mode" in str(e), str(e)
    else:
        assert j.shape == (6, 6) and np.all(np.isfinite(j))


def _named(e: Exception, *names) -> bool:
    return any(n in str(e) for n in names)


@given(st.data())
def test_make_virtual_env_rejects_junk(data):
    from dataclasses import fields

    from mepam_env.haptics import VIRTUAL_ENVS, make_virtual_env

    name = data.draw(st.one_of(st.sampled_from(sorted(VIRTUAL_ENVS)), junk), label="name")
    if not isinstance(name, str) or name not in VIRTUAL_ENVS:
        with pytest.raises((ValueError, TypeError), match="virtual environment"):
            make_virtual_env(name)
        return
    field = data.draw(st.sampled_from([f.name for f in fields(VIRTUAL_ENVS[name])] + ["dt_s"]), label="field")
    value = data.draw(anything, label="value")
    try:
        venv = make_virtual_env(name, **{field: value})
    except (ValueError, TypeError) as e:
        assert _named(e, field), str(e)
    else:
        w = venv.wrench(np.array([0.0, 0.0, 0.2]), np.zeros(3), np.eye(3), np.zeros(3))
        assert np.all(np.isfinite(w))


@given(st.data())
def test_make_profile_rejects_junk(data):
    from dataclasses import fields

    from mepam_env.haptics import PROFILES, make_profile

    name = data.draw(st.one_of(st.sampled_from(sorted(PROFILES)), junk), label="name")
    if not isinstance(name, str) or name not in PROFILES:
        with pytest.raises((ValueError, TypeError), match="profile"):
            make_profile(name)
        return
    field = data.draw(st.sampled_from([f.name for f in fields(PROFILES[name]) if f.name != "rng"]), label="field")
    value = data.draw(anything, label="value")
    try:
        prof = make_profile(name, rng=np.random.default_rng(0), **{field: value})
    except (ValueError, TypeError) as e:
        assert _named(e, field), str(e)
    else:
        for t in (0.0, 0.37, 1.9):
            cmd = prof.command(t)
            assert np.all(np.isfinite(cmd.force_n)) and np.all(np.isfinite(cmd.moment_nm))


_ENV = []


def _env():
    if not _ENV:
        import gymnasium as gym

        import mepam_env

        _ENV.append(gym.make(mepam_env.ENV_ID, disable_env_checker=True).unwrapped)
        _ENV[0].reset(seed=0)
    return _ENV[0]


@given(st.one_of(anything, hnp.arrays(np.float64, st.just((6,)), elements=st.floats(-1e6, 1e6))))
def test_step_rejects_malformed_actions(action):
    env = _env()
    try:
        obs, r, term, trunc, info = env.step(action)
    except (ValueError, TypeError) as e:
        assert "action" in str(e), str(e)
        return
    a = np.asarray(action, dtype=np.float64).reshape(-1)
    assert a.shape == (6,) and np.all(np.isfinite(a))  # only 6 finite real numbers are stepped
    assert info["action_clipped"] == int(np.sum(np.abs(a) > 1.0))  # clipped, and counted
    assert np.all(np.isfinite(obs)) and np.isfinite(r)
    if term or trunc:
        env.reset(seed=0)


@given(st.one_of(junk, st.dictionaries(st.sampled_from(["task", "profile", "pose", "device", "bogus"]), anything,
                                       min_size=1, max_size=2)))
def test_reset_rejects_malformed_options(options):
    env = _env()
    try:
        obs, info = env.reset(seed=1, options=options)
    except (ValueError, TypeError) as e:
        assert "option" in str(e), str(e)
    else:
        assert np.all(np.isfinite(obs)) and info["estimate_ok"]


@given(st.one_of(junk, st.integers(-5, 2**70)))
def test_reset_rejects_junk_seed(seed):
    env = _env()
    try:
        env.reset(seed=seed)
    except (ValueError, TypeError) as e:
        assert "seed" in str(e), str(e)
    else:
        assert seed is None or (int(seed) == seed and seed >= 0)


@given(hnp.arrays(np.float64, st.just((3, 3)), elements=floats), st.floats(0.0, 1.0))
def test_tracking_gate_never_accepts_non_finite(vertices, dt_s):
    from mepam_env.control.tracking_gate import TrackingGate

    home = np.array([[0.05, 0.0, 0.2], [-0.025, 0.043, 0.2], [-0.025, -0.043, 0.2]])
    gate = TrackingGate()
    gate.reset(0.0, home)
    for k in range(6):  # a first rejection, then enough for the re-acquisition rule to be tried
        ok = gate.check(dt_s + 0.004 * k, vertices)
        assert gate.reason in ("ok", "jump", "reacquired")
        if not np.all(np.isfinite(vertices)):
            assert not ok and gate.reason == "jump"
        assert ok == (gate.reason != "jump")
