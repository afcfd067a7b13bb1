"""MEPaM-Haptic-v0 from the user's side of Gymnasium, SB3 and the command-line tools.

Everything here goes through public entry points: ``gym.make`` / ``gym.make_vec``, Gymnasium's
wrappers, SB3's checker and callbacks, the console-script targets and ``python -m``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
import warnings
from importlib import import_module
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

import mepam_env
from mepam_env.env import HELD_OUT_PROFILES

ROOT = Path(__file__).resolve().parents[1]
ID = mepam_env.ENV_ID
SMALL = (96, 72)  # render size: software rendering is slow


def _limit_warnings(caught) -> list[str]:
    return [str(w.message) for w in caught if "max_episode_steps" in str(w.message)]


# ---------------------------------------------------------------- 1. TimeLimit agrees with the env
def test_registered_time_limit_and_time_aware_observation():
    env = gym.wrappers.TimeAwareObservation(gym.make(ID, pose_source="oracle"))
    assert env.spec.max_episode_steps == mepam_env.MAX_EPISODE_STEPS == 2000
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(np.zeros(6, np.float32))
    assert obs.shape == (63,) and obs[-1] == 1.0  # the TimeLimit's elapsed steps, appended
    env.close()


def test_agents_envs_pass_matching_max_episode_steps():
    from agents.runs import make_env, make_single_env

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = make_single_env(ID, {"episode_length_s": 0.03, "pose_source": "oracle"}, seed=0)
        env.reset(seed=0)
        n = 0
        done = False
        while not done:
            _, _, term, trunc, _ = env.step(np.zeros(6, np.float32))
            n, done = n + 1, term or trunc
        env.close()
        env = make_env(ID, control_hz=500.0, pose_source="oracle")  # 2 s at 500 Hz
        assert env.spec.max_episode_steps == mepam_env.max_episode_steps(2.0, 500.0) == 1000
        env.reset(seed=0)
        env.close()
    assert n == 30 and trunc
    assert _limit_warnings(caught) == []
    # a shorter episode without max_episode_steps: the env's own limit ends it, nothing to say
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = gym.make(ID, episode_length_s=0.03, pose_source="oracle")
        env.reset(seed=0)
        for _ in range(30):
            *_, trunc, _ = env.step(np.zeros(6, np.float32))
        env.reset(seed=1)
        env.close()
    assert trunc and _limit_warnings(caught) == []
    # a longer one without it: the registered TimeLimit (2,000 steps) cuts it, and the env says so once
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = gym.make(ID, episode_length_s=2.5, pose_source="oracle", reset_noise_m=0.0, profile="constant")
        env.reset(seed=0)
        n, done = 0, False
        while not done:
            _, _, term, trunc, _ = env.step(np.zeros(6, np.float32))
            n, done = n + 1, term or trunc
        env.reset(seed=1)
        env.close()
    assert n == 2000 and trunc and not term
    assert len(_limit_warnings(caught)) == 1


# ---------------------------------------------------------------- 2. packaging and entry points
def _pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_console_scripts_parse_and_import():
    scripts = _pyproject()["project"]["scripts"]
    assert set(scripts) == {"mepam-train", "mepam-evaluate", "mepam-benchmark", "mepam-train-rllib", "mepam-sweep"}
    for target in scripts.values():
        module, _, func = target.partition(":")
        assert callable(getattr(import_module(module), func))


@pytest.mark.parametrize("script", ["mepam-train", "mepam-evaluate", "mepam-benchmark"])
def test_console_script_help(script, capsys):
    module, _, func = _pyproject()["project"]["scripts"][script].partition(":")
    with pytest.raises(SystemExit) as e:
        getattr(import_module(module), func)(["--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert "usage:" in out
    if script == "mepam-train":
        assert "MEPAM_RUNS_DIR" in out and "ppo_residual_plucker" in out


def test_benchmark_outputs_default_to_documented_place(capsys, monkeypatch):
    from agents.benchmark.__main__ import main

    monkeypatch.delenv("MEPAM_RESULTS_DIR", raising=False)
    with pytest.raises(SystemExit):
        main(["wall", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "results/wall" in out and "MEPAM_RESULTS_DIR" in out and "current directory" in out


def test_configs_are_package_data_and_found_by_name(tmp_path):
    from agents.config import load_config
    from agents.paths import CONFIG_DIR, shipped_configs

    assert CONFIG_DIR == ROOT / "agents" / "configs"
    assert (ROOT / "configs").is_symlink() and (ROOT / "configs").resolve() == CONFIG_DIR
    data = _pyproject()["tool"]["setuptools"]["package-data"]["agents"]
    assert "configs/*.yaml" in data
    assert {"ppo_residual_plucker", "sac_residual_plucker", "ppo_residual_image"} <= set(shipped_configs())
    by_name = load_config("ppo_residual_plucker")
    assert load_config("ppo_residual_plucker.yaml") == by_name
    assert load_config(ROOT / "configs" / "ppo_residual_plucker.yaml") == by_name  # the README's path
    with pytest.raises(FileNotFoundError, match="shipped"):
        load_config("no_such_config")


def test_readme_commands_work_from_any_directory(tmp_path):
    """``python -m agents.train --config NAME`` outside the repository (the installed package stands in as
    PYTHONPATH, since reinstalling the shared venv is not an option here)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "egl"}
    for args in (["-m", "agents.train", "--config", "ppo_residual_plucker", "--print-config"],
                 ["-m", "agents.train", "-c", "configs/ppo_residual_plucker.yaml", "--print-config"]):
        r = subprocess.run([sys.executable, *args], cwd=tmp_path, env=env, capture_output=True, text=True,
                           timeout=300)
        assert r.returncode == 0, r.stderr
        assert yaml.safe_load(r.stdout)["name"] == "ppo_residual_plucker"
    r = subprocess.run([sys.executable, "-m", "agents.evaluate", "--help"], cwd=tmp_path, env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and "--video" in r.stdout


# ---------------------------------------------------------------- 3. video
def _video_props(path: Path) -> tuple[int, float, str]:
    import imageio.v2 as imageio

    reader = imageio.get_reader(str(path), format="FFMPEG")
    meta = reader.get_meta_data()
    n = reader.count_frames()
    reader.close()
    return n, float(meta["fps"]), str(meta.get("codec", ""))


@pytest.mark.render
def test_record_video_duration_matches_simulated_time(tmp_path):
    n_steps = 200
    env = gym.make(ID, render_mode="rgb_array_list", render_size=SMALL, pose_source="oracle")
    assert env.metadata["render_fps"] == 50
    env = gym.wrappers.RecordVideo(env, str(tmp_path / "videos"), episode_trigger=lambda k: k == 0,
                                   disable_logger=True)
    env.reset(seed=0)
    for _ in range(n_steps):
        env.step(np.zeros(6, np.float32))
    env.close()
    (video,) = (tmp_path / "videos").glob("*.mp4")
    frames, fps, codec = _video_props(video)
    assert fps == 50.0
    dt = env.unwrapped.dt
    assert abs(frames / fps - n_steps * dt) <= 1.0 / fps + 1e-9
    assert codec == "h264"


@pytest.mark.render
def test_write_mp4_is_h264_and_missing_writer_is_one_clear_error(tmp_path, monkeypatch):
    import importlib.util

    from agents import evaluate

    frames = [np.full((72, 96, 3), k * 20, np.uint8) for k in range(10)]
    evaluate.write_mp4(tmp_path / "a.mp4", frames, 50)
    n, fps, codec = _video_props(tmp_path / "a.mp4")
    assert (n, fps, codec) == (10, 50.0, "h264")

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "imageio_ffmpeg" else real(name, *a))
    with pytest.raises(RuntimeError, match="imageio-ffmpeg"):
        evaluate.write_mp4(tmp_path / "b.mp4", frames, 50)
    assert not (tmp_path / "b.mp4").exists()


# ---------------------------------------------------------------- 4. evaluation during training
def test_fixed_episodes_repeat_after_restart():
    from agents.runs import FixedEpisodes, held_out_episodes

    eps = held_out_episodes(5, seed=7)
    assert eps == [(HELD_OUT_PROFILES[k % len(HELD_OUT_PROFILES)], 7 + k) for k in range(5)]
    env = FixedEpisodes(gym.make(ID, pose_source="oracle", info_mode="scalars"), eps[:2])
    first = [env.reset(seed=123) for _ in range(3)]
    env.restart()
    again = [env.reset() for _ in range(2)]
    from mepam_env.env.info import PROFILE_CODES

    expected = [PROFILE_CODES.index(p) for p, _ in eps[:2] + eps[:1]]
    assert [info["profile_id"] for _, info in first] == expected
    for (o1, i1), (o2, i2) in zip(first[:2], again):
        np.testing.assert_array_equal(o1, o2)
        assert i1["profile_id"] == i2["profile_id"]
    np.testing.assert_array_equal(first[0][0], first[2][0])  # cycles
    env.close()


@pytest.mark.slow
def test_short_training_writes_rmse_to_tensorboard(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from agents.config import load_config
    from agents.train import train

    cfg = load_config("ppo_residual_plucker", [
        "total_timesteps=256", "n_envs=1", "progress_bar=false", "verbose=0", "checkpoint.freq=0",
        "env_kwargs.episode_length_s=0.05", "env_kwargs.pose_source=oracle",
        "hyperparams.n_steps=64", "hyperparams.batch_size=64", "hyperparams.n_epochs=1",
        "eval.freq=128", "eval.n_episodes=2"])
    run = train(cfg, tmp_path / "run")
    (event_dir,) = {p.parent for p in (run / "tb").rglob("events.out.tfevents.*")}
    acc = EventAccumulator(str(event_dir))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    # rollout/* needs 1,000 steps before a rollout's end records it: in a 256-step run only the dump at
    # the end of training writes it
    for tag in ("eval/force_rmse_n", "eval/moment_rmse_nm", "rollout/force_rmse_n", "rollout/moment_rmse_nm",
                "train/loss"):
        assert tag in tags, (tag, sorted(tags))
    evals = acc.Scalars("eval/force_rmse_n")
    assert [e.step for e in evals] == [128, 256]
    assert all(np.isfinite(e.value) and e.value >= 0 for e in evals)
    ev = np.load(run / "eval" / "evaluations.npz")
    assert ev["ep_lengths"].shape == (2, 2) and (ev["ep_lengths"] == 50).all()


# ---------------------------------------------------------------- 5. info modes
def test_make_vec_with_scalar_info_gives_numeric_arrays():
    envs = gym.make_vec(ID, num_envs=2, vectorization_mode="sync", pose_source="oracle", info_mode="scalars")
    envs.reset(seed=0)
    _, _, _, _, infos = envs.step(np.zeros((2, 6), np.float32))
    envs.close()
    for k, v in infos.items():
        assert isinstance(v, np.ndarray) and v.dtype != object and v.dtype.kind in "biuf", k
        assert v.shape[0] == 2, k
    assert infos["position_true_m"].shape == (2, 3) and infos["rotation_true"].shape == (2, 9)
    assert infos["wrench_commanded"].shape == (2, 6)


def test_training_envs_keep_the_documented_info_keys():
    from agents.runs import TRAIN_INFO_KEYS, SlimInfo, make_single_env

    env = make_single_env(ID, {"pose_source": "oracle"}, seed=0, slim_info=True)
    assert any(isinstance(w, SlimInfo) for w in _chain(env))
    env.reset(seed=0)
    *_, info = env.step(np.zeros(6, np.float32))
    assert {"force_error_n", "moment_error_nm", "termination"} <= set(info) <= set(TRAIN_INFO_KEYS)
    env.close()


def _chain(env):
    while True:
        yield env
        if not hasattr(env, "env"):
            return
        env = env.env


# ---------------------------------------------------------------- 6. rl-zoo3
def test_rl_zoo3_hyperparameter_file():
    from stable_baselines3 import PPO

    path = ROOT / "agents" / "configs" / "rl_zoo3" / "ppo.yml"
    conf = yaml.safe_load(path.read_text())
    hp = dict(conf[ID])
    for key in ("n_timesteps", "policy", "n_envs", "normalize", "env_kwargs", "policy_kwargs"):
        assert key in hp, key
    env_kwargs = hp.pop("env_kwargs")
    env = gym.make(ID, **env_kwargs)  # the kwargs are the env's
    env.close()
    policy_kwargs = eval(hp.pop("policy_kwargs"), {"nn": __import__("torch").nn})  # zoo evaluates this string
    for key in ("n_timesteps", "n_envs", "normalize", "env_wrapper", "callback"):
        hp.pop(key, None)
    hp["learning_rate"] = float(str(hp["learning_rate"]).removeprefix("lin_"))
    PPO(hp.pop("policy"), "Pendulum-v1", policy_kwargs=policy_kwargs, device="cpu", **hp)  # every key accepted


# ---------------------------------------------------------------- 7. the env's side, as a user sees it
def test_sb3_check_env_on_the_made_env():
    from stable_baselines3.common.env_checker import check_env

    env = gym.make(ID, pose_source="oracle")
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        check_env(env.unwrapped, warn=True)
    env.close()


def test_reset_options_select_task_profile_pose():
    env = gym.make(ID, pose_source="oracle", task="wall", profile="step")
    from mepam_env.kinematics import home_pose

    home = home_pose()
    pose = list(home.to_vector())  # the paper's [x, y, z, phi, theta, psi]
    _, info = env.reset(seed=0, options={"task": "sphere", "profile": "chirp", "pose": pose})
    assert (info["task"], info["profile"]) == ("sphere", "chirp")
    assert info["pose_true"].error_to(home)[0] < 1e-9
    _, info = env.reset(seed=0)
    assert (info["task"], info["profile"]) == ("wall", "step")
    for bad in ({"profle": "chirp"}, {"profile": "no_such_profile"}, {"pose": [0, 0, 5.0, 0, 0, 0]}):
        with pytest.raises(ValueError):
            env.reset(seed=0, options=bad)
    env.close()


def test_unwrapped_model_data_dt_and_info_wrenches():
    import mujoco

    env = gym.make(ID, pose_source="oracle", task="wall", profile="push_into_wall")
    u = env.unwrapped
    assert isinstance(u.model, mujoco.MjModel) and isinstance(u.data, mujoco.MjData)
    assert u.dt == pytest.approx(1e-3)
    env.reset(seed=0)
    a = np.array([2.0, -0.5, 0.0, 0.0, 0.0, -3.0], np.float32)
    _, _, _, _, info = env.step(a)
    assert info["action_clipped"] == 2
    expected = info["wrench_desired"] + np.clip(a, -1, 1) * u.action_scale
    np.testing.assert_allclose(info["wrench_commanded"], expected, atol=1e-12)
    assert u.data.time == pytest.approx(info["time_s"])
    env.close()


@pytest.mark.render
def test_render_modes_and_camera_through_the_wrapper_chain(monkeypatch):
    frames = {}
    for mode in ("rgb_array", "depth_array"):
        env = gym.make(ID, render_mode=mode, render_size=SMALL, pose_source="oracle")
        env.reset(seed=0)
        frames[mode] = env.render()
        env.close()
    assert frames["rgb_array"].shape == (72, 96, 3) and frames["rgb_array"].dtype == np.uint8
    assert frames["depth_array"].shape == (72, 96) and frames["depth_array"].dtype == np.float32

    env = gym.make(ID, render_mode="rgb_array_list", render_size=SMALL, pose_source="oracle", render_every=10)
    assert env.metadata["render_fps"] == 100
    env.reset(seed=0)
    for _ in range(30):
        env.step(np.zeros(6, np.float32))
    assert len(env.render()) == 4 and env.render() == []  # reset + 3, then nothing new
    env.close()

    leg = gym.make(ID, render_mode="rgb_array", render_size=SMALL, pose_source="oracle", camera_name="leg_camera")
    leg = gym.wrappers.RecordEpisodeStatistics(leg)
    assert leg.get_wrapper_attr("camera_name") == "leg_camera"
    leg.reset(seed=0)
    assert not np.array_equal(leg.render(), frames["rgb_array"])
    leg.close()

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    from mepam_env.env import MEPaMHapticEnv

    with pytest.raises(ValueError, match="display"):
        MEPaMHapticEnv(render_mode="human")
    # gym.make reaches the constructor (the entry point declares "human"), so the same one clear line
    with pytest.raises(ValueError, match="needs a display"):
        gym.make(ID, render_mode="human", render_size=SMALL, pose_source="oracle")


def test_reset_option_device_selects_the_true_device():
    from mepam_env import MEPaMParams
    from mepam_env.device import DeviceErrors

    dev = DeviceErrors.preset("typical").sample(np.random.default_rng(5), MEPaMParams())
    env = gym.make(ID, pose_source="encoder", device_errors="typical")
    _, info = env.reset(seed=0)
    drawn = info["device_id"]
    _, info = env.reset(seed=0, options={"device": dev})
    assert info["device_id"] == int(dev.device_id, 16) != drawn
    _, info = env.reset(seed=0)  # the next episode draws again, from the seed
    assert info["device_id"] == drawn
    with pytest.raises(ValueError, match="TrueDevice"):
        env.reset(options={"device": "typical"})
    env.close()
    nominal = gym.make(ID, pose_source="oracle")
    with pytest.raises(ValueError, match="device_errors"):
        nominal.reset(options={"device": dev})
    nominal.close()
