"""MEPaM-Haptic-v0: Gymnasium / SB3 conformance, determinism, pickling, vector envs, physics."""

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mepam_env  # noqa: F401  (registers the id)
from mepam_env.env import MEPaMHapticEnv
from mepam_env.haptics import PlaneWall, make_profile

ID = "MEPaM-Haptic-v0"
INFO_KEYS = ("pose_true", "pose_estimate", "estimation_error_m", "estimation_error_rad", "wrench_desired",
             "wrench_ideal", "wrench_felt", "torques", "estimate_ok", "reward_transparency", "reward_action")


@pytest.mark.parametrize("obs_mode", ["plucker", "state", "image"])
@pytest.mark.parametrize("action_mode", ["residual", "wrench", "torque"])
def test_gymnasium_check_env_without_warnings(obs_mode, action_mode):
    env = gym.make(ID, obs_mode=obs_mode, action_mode=action_mode, render_mode="rgb_array")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=False)
    assert not caught, [str(w.message) for w in caught]
    env.close()


def test_sb3_check_env():
    from stable_baselines3.common.env_checker import check_env as sb3_check

    for obs_mode in ("plucker", "image"):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            sb3_check(MEPaMHapticEnv(obs_mode=obs_mode), warn=True)


def test_module_syntax_id_and_info_terms():
    env = gym.make("mepam_env:" + ID)
    obs, info = env.reset(seed=1)
    env.action_space.seed(1)  # sample() draws from the space's own generator: seed it for a reproducible action
    obs, reward, *_, info = env.step(env.action_space.sample())
    for key in INFO_KEYS:
        assert key in info
    assert reward == pytest.approx(info["reward_transparency"] + info["reward_action"], abs=1e-12)
    env.close()


def rollout(env, seed, n):
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(n):
        obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
        out += [obs, r, info["wrench_felt"], info["pose_estimate"].position]
        if term or trunc:
            obs, _ = env.reset()
    return out


def test_each_registered_version_runs_its_own_integration():
    """``MEPaM-Haptic-v2`` is the class's defaults; v1 is them with ``v1_sim_options()`` (MuJoCo's
    ``implicit`` integrator, 1e-5 passive damping), bit for bit over a random-action roll-out; and the
    two integrations do differ on the same roll-out (oracle source: only the physics can differ)."""
    from mepam_env.env import v1_sim_options

    def run(env):
        return rollout(env.unwrapped, 2, 200)

    kw = dict(pose_source="oracle")
    v2, v1 = run(gym.make("MEPaM-Haptic-v2", **kw)), run(gym.make("MEPaM-Haptic-v1", **kw))
    for got, ref in ((v2, run(MEPaMHapticEnv(**kw))), (v1, run(MEPaMHapticEnv(sim_options=v1_sim_options(), **kw)))):
        for x, y in zip(got, ref):
            np.testing.assert_array_equal(x, y)
    assert any(not np.array_equal(x, y) for x, y in zip(v1, v2))


def test_seeded_rollouts_are_identical_and_seeds_differ():
    kw = dict(pose_source="vision", noise=("gaussian", 0.5))
    a = rollout(MEPaMHapticEnv(**kw), 3, 300)
    b = rollout(MEPaMHapticEnv(**kw), 3, 300)
    c = rollout(MEPaMHapticEnv(**kw), 4, 300)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    assert any(not np.array_equal(x, y) for x, y in zip(a, c))


@pytest.mark.parametrize("device_errors", ["none", "worn"])
def test_pickle_round_trip_continues_identically(device_errors):
    """With a true device the clone's encoders read its own simulation (the belt torque at the sample)
    and its joint play keeps its loads and moved bodies: both diverged from the original before."""
    env = MEPaMHapticEnv(device_errors=device_errors, pose_source="encoder")
    env.reset(seed=5)
    for _ in range(50):
        env.step(np.full(6, 0.3, np.float32))
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(100):
        o1, r1, *_ = env.step(np.full(6, -0.2, np.float32))
        o2, r2, *_ = clone.step(np.full(6, -0.2, np.float32))
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec(mode):
    envs = gym.make_vec(ID, num_envs=2, vectorization_mode=mode)
    obs, _ = envs.reset(seed=[1, 2])
    envs.action_space.seed(0)  # reproducible actions, independent of test order
    assert obs.shape == (2, 62) and obs.dtype == np.float32
    for _ in range(20):
        obs, rew, term, trunc, info = envs.step(envs.action_space.sample())
    assert np.all(np.isfinite(obs)) and np.all(np.isfinite(rew))
    envs.close()


def test_random_actions_never_give_nan():
    rng = np.random.default_rng(0)
    for kw in (dict(), dict(action_mode="torque"), dict(action_mode="wrench", pose_source="encoder"),
               dict(obs_mode="state", task="sphere"), dict(task="spring", profile="follow_path")):
        env = MEPaMHapticEnv(**kw)
        env.reset(seed=0)
        for _ in range(600):
            obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
            assert np.all(np.isfinite(obs)) and np.isfinite(r)
            assert env.observation_space.contains(obs)
            if term or trunc:
                env.reset()


def test_oracle_quasi_static_wall_force_matches_ideal():
    """Pushing quasi-statically into a 2000 N/m wall with the ground-truth pose: felt = ideal (2 %)."""
    wall = PlaneWall(point_m=(0, 0, 0.176), normal=(0, 0, 1), stiffness_n_per_m=2000.0, damping_ns_per_m=4.0)
    env = MEPaMHapticEnv(pose_source="oracle", task=wall, episode_length_s=3.0, reset_noise_m=0.0,
                         profile=make_profile("push_into_wall", peak_force_n=3.0, ramp_s=1.0))
    env.reset(seed=0)
    felt, ideal = [], []
    for k in range(3000):
        _, _, term, _, info = env.step(np.zeros(6, np.float32))
        assert not term, info["termination"]
        if k >= 2500:
            felt.append(info["wrench_felt"][2])
            ideal.append(info["wrench_ideal"][2])
    felt, ideal = np.mean(felt), np.mean(ideal)
    assert ideal > 1.0  # in contact, pushing
    assert abs(felt - ideal) <= 0.02 * ideal, (felt, ideal)


def test_bad_arguments_raise_naming_them():
    for kw, name in ((dict(obs_mode="pixels"), "obs_mode"), (dict(action_mode="x"), "action_mode"),
                     (dict(pose_source="gps"), "pose_source"), (dict(control_hz=700.0), "control_hz"),
                     (dict(camera_hz=-1.0), "camera_hz"), (dict(task="lava"), "lava"),
                     (dict(profile="dance"), "dance"), (dict(noise="loud"), "noise"),
                     (dict(episode_length_s=0.0), "episode_length_s"), (dict(image_size=(3, 3)), "image_size")):
        with pytest.raises(ValueError, match=name):
            MEPaMHapticEnv(**kw)


def _estimation_rms(pose_source, seed=0, steps=1500):
    env = MEPaMHapticEnv(pose_source=pose_source, profile="follow_path", task="spring")
    env.reset(seed=seed)
    err = []
    for _ in range(steps):
        *_, info = env.step(np.zeros(6, np.float32))
        err.append(info["estimation_error_m"])
    return float(np.sqrt(np.mean(np.square(err))))


def test_filtered_and_fused_sources_beat_raw_vision():
    # Three seeds, not one. Measured filtered/raw RMS ratios on seeds 0-3: 0.72, 0.72, 0.69, 0.80
    # (sd ~0.05 between seeds), so the mean of three has sd ~0.03: mean < 0.85 is ~3 sd above the
    # expected 0.73, and every single seed < 0.9 (2 sd above the worst seen). The old bound (one
    # seed, < 0.95) would pass a filter that removes only 5 % of the error.
    ratios, fused_all = [], []
    for seed in (0, 1, 2):
        raw = _estimation_rms("vision", seed)
        ratios.append(_estimation_rms("vision_filtered", seed) / raw)
        fused_all.append(_estimation_rms("vision_fused", seed))
        assert 3e-4 < raw < 2e-3, raw  # the paper's 1-px model: ~1e-4 m per axis rounding, a few axes
    assert np.mean(ratios) < 0.85 and max(ratios) < 0.9, ratios
    # fusing the encoders (1e-4 rad each, |J| ~ 0.3 m/rad -> ~3e-5 m per reading) and averaging them at
    # 1 kHz over the filter's time constant: measured 1.2e-6 - 2.2e-6 m on seeds 0-3; 1e-5 allows 4.5x
    assert max(fused_all) < 1e-5, fused_all


def test_compiled_bookkeeping_matches_the_layout_and_reference_functions():
    from mepam_env.env._kernels import fill_plucker_obs
    from mepam_env.env.observations import PLUCKER_HIGH, PLUCKER_LOW, PLUCKER_OFFSETS, PLUCKER_SIZE, PLUCKER_SLICES as S

    rng = np.random.default_rng(0)
    fields = dict(plucker=rng.uniform(0, 1, (3, 7)), q=rng.normal(size=6), qd=rng.normal(size=6),
                  b=rng.normal(size=(3, 3)) * 0.1, rot=np.linalg.qr(rng.normal(size=(3, 3)))[0],
                  tw=rng.normal(size=6), wd=rng.normal(size=6), a=rng.uniform(-1, 1, 6))
    o = np.zeros(PLUCKER_SIZE, np.float32)
    fill_plucker_obs(o, fields["plucker"], fields["q"], fields["qd"], fields["b"], fields["rot"], fields["tw"],
                     fields["wd"], fields["a"], True, 0.25, PLUCKER_OFFSETS, PLUCKER_LOW, PLUCKER_HIGH)
    f32 = lambda x: np.asarray(x, np.float32).reshape(-1)  # noqa: E731
    np.testing.assert_array_equal(o[S["plucker"]], f32(fields["plucker"]))
    np.testing.assert_array_equal(o[S["q"]], f32(fields["q"]))
    np.testing.assert_array_equal(o[S["qd"]], f32(fields["qd"]))
    np.testing.assert_array_equal(o[S["position_hat"]], f32(fields["b"][0]))
    np.testing.assert_array_equal(o[S["rotation_hat"]], f32(fields["rot"][:, :2].T))
    np.testing.assert_array_equal(o[S["twist_hat"]], f32(fields["tw"]))
    np.testing.assert_array_equal(o[S["wrench_desired"]], f32(fields["wd"]))
    np.testing.assert_array_equal(o[S["last_action"]], f32(fields["a"]))
    assert o[S["estimate_ok"]][0] == 1.0 and o[S["estimate_age"]][0] == np.float32(0.25)

    env = MEPaMHapticEnv(pose_source="vision", noise=("gaussian", 1.0))
    env.reset(seed=2)
    for _ in range(30):
        *_, info = env.step(np.full(6, 0.5, np.float32))
    truth, est = info["pose_true"], info["pose_estimate"]
    ep, er = truth.error_to(est)
    assert abs(info["estimation_error_m"] - ep) < 1e-15 and abs(info["estimation_error_rad"] - er) < 1e-12
    np.testing.assert_allclose(info["wrench_felt"], env.physics.felt_wrench(), atol=1e-12)


def test_vision_image_source_end_to_end():
    """Rendered frames -> OpenCV extraction -> estimator inside the loop (real pixels, no mock)."""
    env = MEPaMHapticEnv(pose_source="vision_image", profile="push_into_wall", camera_hz=250.0)
    for seed in (0, 1):
        env.reset(seed=seed)
        err, speed = [], []
        for _ in range(40):
            *_, term, _, info = env.step(np.zeros(6, np.float32))
            assert not term and info["estimate_ok"]
            err.append(info["estimation_error_m"])
            speed.append(np.linalg.norm(env.physics.centroid_twist()[:3]))
        # Budget: the hold (latency 4 ms + period 4 ms) at the measured speed (< 1 mm/s here) is
        # <= 8e-3 s * max speed < 1e-5 m; the static 640 x 480 extraction error was 1.3e-5 - 2.9e-5 m
        # on seeds 0 and 1 (fx = 312.5 px: 1 px ~ 0.6 mm at 0.2 m, the sub-pixel fit ~0.02 px). 1e-4 m
        # is 3x the worst seen plus the hold; the old 1e-3 m would pass a 1.5-px extraction bias.
        assert max(speed) < 2e-3, max(speed)
        assert max(err[8:]) < 1e-4 + 8e-3 * max(speed), err
    assert env.source.image is not None and env.source.image.shape == (480, 640, 3)


def test_bad_actions_raise_naming_the_action():
    env = MEPaMHapticEnv()
    env.reset(seed=0)
    for bad in (np.full(6, np.nan), np.zeros(5), [0.0] * 7):
        with pytest.raises(ValueError, match="action"):
            env.step(bad)
    obs, *_ = env.step(np.full(6, 5.0))  # out of range is clipped to [-1, 1]
    assert np.all(obs[54:60] == 1.0)


def test_contact_gated_residual_is_exactly_zero_in_free_space():
    gated = MEPaMHapticEnv(residual_gate="contact", task="free", pose_source="oracle")
    plain = MEPaMHapticEnv(task="free", pose_source="oracle")
    gated.reset(seed=0)
    plain.reset(seed=0)
    for _ in range(50):
        *_, ig = gated.step(np.ones(6, np.float32))
        *_, ip = plain.step(np.zeros(6, np.float32))
        np.testing.assert_array_equal(ig["torques"], ip["torques"])
    with pytest.raises(ValueError, match="residual_gate"):
        MEPaMHapticEnv(residual_gate="sometimes")


def test_free_fraction_scales_the_residual_in_free_space_only():
    """``residual_free_fraction`` f: in free space the gated env with action a applies what the ungated
    env applies with f a (J^T is linear in the wrench); in contact the full residual acts; out of
    range or without the contact gate it is refused, naming the parameter."""
    f = 0.3
    a = np.array([0.8, -0.5, 0.3, 0.2, -0.9, 0.6], np.float32)
    for task, contact in (("free", False), ("spring", True)):  # the spring's F_d is nonzero off its anchor
        leaky = MEPaMHapticEnv(residual_gate="contact", residual_free_fraction=f, task=task, pose_source="oracle")
        plain = MEPaMHapticEnv(task=task, pose_source="oracle")
        leaky.reset(seed=0)
        plain.reset(seed=0)
        for _ in range(30):
            *_, il = leaky.step(a)
            *_, ip = plain.step(a if contact else (f * a.astype(np.float64)))
            assert np.any(il["wrench_desired"] != 0.0) == contact
            np.testing.assert_allclose(il["wrench_commanded"], ip["wrench_commanded"], rtol=1e-12, atol=1e-15)
            np.testing.assert_allclose(il["torques"], ip["torques"], rtol=1e-9, atol=1e-12)
    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(ValueError, match=r"residual_free_fraction.*\[0, 1\]"):
            MEPaMHapticEnv(residual_gate="contact", residual_free_fraction=bad)
    with pytest.raises(ValueError, match="residual_free_fraction.*residual_gate='contact'"):
        MEPaMHapticEnv(residual_free_fraction=0.5)
