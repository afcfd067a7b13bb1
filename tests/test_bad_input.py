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
