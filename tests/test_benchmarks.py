"""Smoke tests of the ``env``, ``wall`` and ``controllers`` benchmark modes (tiny settings, well under 60 s)."""

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from agents.benchmark.__main__ import main
from agents.benchmark.traces import energy_balance, step_response


def test_env_mode_tiny(tmp_path, capsys):
    rc = main(["env", "--quick", "--speed-steps", "60", "--sweep-steps", "90", "--out", str(tmp_path)])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "Reacher-v5" in text and "ratio" in text and "real-time factor" in text
    assert "uncaught exceptions 0 (OK)" in text
    assert (tmp_path / "speed.csv").exists() and (tmp_path / "summary.json").exists()


def test_env_speed_alternates_blocks_of_real_envs():
    """The speed protocol's interleaving: ``n`` steps of each env in alternating blocks (the last
    one shorter), each env stepped exactly ``n`` times, on the real MEPaM and Reacher-v5; a block
    below 1 step is refused, naming the parameter."""
    from agents.benchmark import env_speed as ES

    calls = []

    class Counting(ES.SpeedRun):
        def cpu_s(self, n):
            calls.append((self.name, n))
            return super().cpu_s(n)

    runs = []
    for name, env_id in (("mepam", ES.MEPAM_ID), ("reacher", ES.REFERENCE_ID)):
        r = Counting(env_id, {}, seed=0, warmup=1)
        r.name = name
        runs.append(r)
    sps = ES.interleaved_steps_per_s(runs[0], runs[1], 25, 10)
    assert calls == [("mepam", 10), ("reacher", 10), ("mepam", 10), ("reacher", 10), ("mepam", 5), ("reacher", 5)]
    assert all(math.isfinite(x) and x > 0 for x in sps)
    for r in runs:
        assert r.env.unwrapped.data.time > 0.0 or r.resets > 0  # really stepped
        r.close()
    for bad in (0, -3, 2.5, True):
        with pytest.raises(ValueError, match="block"):
            ES.measure_speed([], block=bad)


def test_wall_mode_quick(tmp_path, capsys):
    rc = main(["wall", "--quick", "--out", str(tmp_path)])
    text = capsys.readouterr().out
    assert rc == 0
    assert "(a) Static wall accuracy" in text and "(b) 5,000 N/m wall" in text
    assert (tmp_path / "wall_5000.png").stat().st_size > 0
    import csv

    rows = list(csv.DictReader(open(tmp_path / "wall_static.csv")))
    oracle = next(r for r in rows if r["source"] == "oracle")
    assert float(oracle["err_pct"]) < 2.0  # the oracle renders the static wall within 2 %


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A 64-step PPO run directory (exercises the trained-run loader)."""
    pytest.importorskip("stable_baselines3")
    from agents.train import main as train_main

    out = tmp_path_factory.mktemp("run") / "tiny"
    config = Path(__file__).resolve().parents[1] / "configs" / "ppo_residual_plucker.yaml"
    rc = train_main(["-c", str(config), "-n", "64", "--n-envs", "1", "--set", "vec_env=dummy",
                     "--set", "eval.enabled=false", "--set", "tensorboard=false", "--set", "progress_bar=false",
                     "--set", "hyperparams.n_steps=64", "--set", "hyperparams.batch_size=32", "--set", "verbose=0",
                     "--out", str(out)])
    assert rc == 0 and (out / "model.zip").exists()
    return out


def test_controllers_mode_tiny(tmp_path, capsys, tiny_run):
    rc = main(["controllers", "--quick", "--sources", "oracle", "vision paper", "--tasks", "wall", "--profiles",
               "ramp", "--episode-s", "0.3", "--run", str(tiny_run), "--out", str(tmp_path)])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "run:tiny" in text and "| vision paper" in text
    for name in ("summary.csv", "cells.csv", "episodes.csv", "wrench_tracking.png", "estimation_error_box.png",
                 "force_rmse.png"):
        assert (tmp_path / name).exists(), name


def test_energy_balance_of_an_ideal_spring_is_zero():
    from mepam_env.haptics import Spring

    s = Spring(stiffness_n_per_m=100.0, damping_ns_per_m=0.0, rotational_stiffness_nm_per_rad=0.0)
    t = np.linspace(0.0, 1.0, 2001)
    c = np.array(s.anchor_m) + 0.01 * np.stack([np.sin(2 * np.pi * t), 0 * t, 0 * t], axis=1)
    rot = np.repeat(np.eye(3)[None], len(t), axis=0)
    mid = 0.5 * (c[1:] + c[:-1])  # force at the mid-point: trapezoidal work, exact for a linear spring
    w = np.concatenate([-100.0 * (mid - np.array(s.anchor_m)), np.zeros((len(mid), 3))], axis=1)
    assert np.abs(energy_balance(c, rot, w, s)).max() < 1e-12


def test_step_response_metrics():
    t = np.arange(1, 3001) * 1e-3
    y = np.where(t < 0.1, 0.0, 1.0 - np.exp(-(t - 0.1) / 0.05) * np.cos(40 * (t - 0.1)))
    sr = step_response(t, y, 0.5, 0.02)
    assert sr["onset_s"] == pytest.approx(0.101, abs=1e-9)
    assert sr["final"] == pytest.approx(1.0, abs=1e-6)
    # Analytic values of y = 1 - exp(-s/tau) cos(w s), s = t - 0.1, tau = 0.05 s, w = 40 rad/s:
    # y' = 0 where tan(w s) = -1 / (w tau), so the first peak is at s* = (pi - atan(1/2)) / 40 = 66.95 ms
    # with y(s*) - 1 = exp(-s*/tau) cos(atan(1/2)) = 0.23446 (23.446 %). Sampling at 1 ms misses the
    # peak by at most |y''| dt^2 / 8 ~ 420 * 1e-6 / 8 = 5e-5 (0.005 %); the final window's mean is 1 within
    # exp(-2.4 / 0.05) ~ 1e-21.
    s_pk = (math.pi - math.atan(0.5)) / 40.0
    assert sr["overshoot_pct"] == pytest.approx(100 * math.exp(-s_pk / 0.05) * math.cos(math.atan(0.5)), abs=0.01)
    assert sr["peak"] == pytest.approx(1 + math.exp(-s_pk / 0.05) * math.cos(math.atan(0.5)), abs=1e-4)
    # settling: the last time |y - 1| = exp(-s/tau) |cos(w s)| leaves the 2 % band is just after the
    # n = 2 peak of |cos| (s = (2 pi - atan(1/2)) / 40; the n = 3 peak is already below 0.02);
    # reported from the onset (0.101 s) to the end of that sample (+1 ms grid rounding)
    g = lambda s: math.exp(-s / 0.05) * abs(math.cos(40 * s)) - 0.02  # noqa: E731
    s2 = (2 * math.pi - math.atan(0.5)) / 40.0
    s_out = brentq(g, s2, (2.5 * math.pi) / 40.0)
    assert sr["settling_time_s"] == pytest.approx(0.1 + s_out - 0.101, abs=1.5e-3)


def test_vision_stats_count_failures_as_beyond():
    from agents.benchmark.vision import BEYOND_M, _stats
    st = _stats([1e-5, 2e-5, 3e-4, float("nan")])
    assert st["n"] == 3 and st["total"] == 4 and st["beyond"] == 0.5  # the failure counts as beyond
    assert st["median"] == 2e-5 and st["max"] == 3e-4 and BEYOND_M == 1e-4
