"""The ``pose``, ``estimator`` and ``vision`` benchmark modes in a subprocess (tiny sizes), their
numbers checked against physics; traces helpers and the shipped pretrained model.

Sanity values (DESIGN.md section 5 and the paper):
* noise ``none``: exact lines -> closed-form error at rounding level (paper ~1e-10 m, 1e-7 rad;
  float64 closed form here: < 1e-9 m, < 1e-6 rad is a generous ceiling);
* ``paper`` (1-px rounding of the border points): ~1e-4 m, ~1e-2 rad -> medians within a decade;
* ``gaussian``: the error is linear in sigma for small noise, so the 1.0 / 0.3 px ratio of medians
  is 3.33 (sampling scatter of a median over 1001 correlated samples: allow 2.3-4.8);
* CRLB proportional to sigma exactly (printed with 3 significant digits: 0.2 %);
* the batch estimator equals the single-sample one exactly (same kernel).
"""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def run_mode(args, tmp_path, timeout=900):
    env = dict(os.environ, PYTHONPATH=str(ROOT), MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    r = subprocess.run([sys.executable, "-m", "agents.benchmark", *args, "--out", str(tmp_path)], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    return r.stdout


def rows(path):
    with open(path) as f:
        return {r[next(iter(r))]: r for r in csv.DictReader(f)}


@pytest.mark.slow
def test_pose_mode_numbers_are_physical(tmp_path):
    out = run_mode(["pose", "--quick", "--batch-n", "1000", "--seed", "0"], tmp_path)
    assert "Accuracy" in out
    acc = rows(tmp_path / "accuracy.csv")
    none, paper = acc["none"], acc["paper"]
    assert int(none["failures"]) == 0 and int(none["samples"]) > 500
    assert float(none["pos max (m)"]) < 1e-9 and float(none["ori max (rad)"]) < 1e-6
    assert 1e-5 < float(paper["pos median (m)"]) < 1e-3 and 1e-3 < float(paper["ori median (rad)"]) < 1e-1
    g03, g10 = float(acc["gaussian 0.3 px"]["pos median (m)"]), float(acc["gaussian 1.0 px"]["pos median (m)"])
    assert 2.3 < g10 / g03 < 4.8, (g03, g10)
    summary = json.loads((tmp_path / "summary.json").read_text())
    for kind, bc in summary["batch_consistency"].items():
        assert bc["ok_flag_mismatches"] == 0 and bc["max_abs_dp_m"] == 0.0, kind


@pytest.mark.slow
def test_estimator_mode_crlb_scales_with_sigma(tmp_path):
    out = run_mode(["estimator", "--quick", "--n-poses", "5", "--draws", "1", "--seed", "0"], tmp_path)
    assert "CRLB" in out
    acc = rows(tmp_path / "accuracy.csv")
    sig = sorted(acc, key=float)
    c = {s: float(acc[s]["CRLB pos"]) for s in sig}
    for s in sig:
        assert c[s] / c[sig[0]] == pytest.approx(float(s) / float(sig[0]), rel=2e-3)  # 3-digit rounding
        # the ML refinement cannot beat the bound by much (5 poses: the ratio has se ~0.3)
        assert float(acc[s]["refined points pos"]) > 0.3 * c[s]
        assert float(acc[s]["closed-form pos"]) >= 0.9 * float(acc[s]["refined points pos"])
    with open(tmp_path / "observability.csv") as f:
        obs = list(csv.DictReader(f))
    for r in obs:
        assert int(r["unobservable"]) <= int(r["reachable"])
        # the position bound at sigma = 1 px: 1 px at ~0.2 m depth with fx = 1000 px is 2e-4 m per
        # edge, averaged over thousands of edge points -> 1e-6 to 1e-3 m
        assert 1e-6 < float(r["centroid std median (m)"]) < 1e-3


@pytest.mark.slow
@pytest.mark.render
def test_vision_mode_extraction_beats_the_one_pixel_model(tmp_path):
    """Sub-pixel edge fits (max line error ~0.05 px) must beat the paper's 1-px rounding model on the
    same full-resolution images: the position error scales with the line error, so by far more than
    3x (measured ~100x on 10 poses)."""
    run_mode(["vision", "--quick", "--seed", "0"], tmp_path)
    with open(tmp_path / "vision_accuracy.csv") as f:
        acc = list(csv.DictReader(f))
    full = {r["lines from"]: r for r in acc if r["image"] == "2048x1536"}
    fit = float(full["extracted"]["median pos err (m)"])
    paper = float(full["paper 1-px noise"]["median pos err (m)"])
    assert 0.0 < fit < paper / 3, (fit, paper)
    assert 1e-5 < paper < 1e-2  # the paper's ~1e-4 m within a decade or two
    for r in acc:
        n_ok, n = (int(x) for x in r["n ok"].split("/"))
        assert n_ok == n > 0, r  # no clean frame fails


# ----------------------------------------------------------------- traces helpers ---
def test_energy_created_is_the_positive_maximum():
    from agents.benchmark.traces import energy_created_j

    t = np.linspace(0.0, 2 * math.pi, 1001)
    assert energy_created_j(np.sin(t) - 0.5) == pytest.approx(0.5, abs=1e-12)  # max of sin at t = pi/2 (on grid)
    assert energy_created_j(-t) == 0.0  # passive: never above zero
    assert energy_created_j(np.zeros(5)) == 0.0
    assert math.isnan(energy_created_j(np.array([])))
    assert math.isnan(energy_created_j(np.array([0.0, np.nan, 1.0])))


def test_window_mean_of_analytic_signals():
    from agents.benchmark.traces import window_mean

    t = np.arange(1001) * 1e-3  # 0 .. 1 s
    # the window is (t_end - w, t_end]: w / dt samples (the boundary sample excluded), so for x = t over
    # the last 0.1 s the samples are 0.901 .. 1.000 (100 of them), mean 0.9505 exactly
    assert window_mean(t, t, 0.1) == pytest.approx(0.9505, abs=1e-12)
    x = np.stack([np.sin(2 * np.pi * 10 * t), 3.0 + 0 * t], axis=1)
    m = window_mean(t, x, 0.5)  # 500 samples 0.501 .. 1.000: 5 whole periods of 100 -> discrete mean 0
    np.testing.assert_allclose(m, [0.0, 3.0], atol=1e-12)


# ---------------------------------------------------------------- pretrained model ---
@pytest.mark.slow
def test_shipped_pretrained_model_loads_and_runs_an_episode():
    pytest.importorskip("stable_baselines3")
    from agents.metrics import NormalizedAgent, run_episode
    from agents.runs import load_run
    from mepam_env.env import MEPaMHapticEnv

    run_dir = ROOT / "agents" / "pretrained" / "ppo_residual_plucker"
    model, vn, cfg = load_run(run_dir)
    assert type(model).__name__ == "PPO" and vn is not None and not vn.training
    kw = {**cfg.env_kwargs, "episode_length_s": 0.2, "profile": "push_into_wall"}
    env = MEPaMHapticEnv(**kw)
    assert model.observation_space.shape == env.observation_space.shape
    res = run_episode(env, NormalizedAgent(model, vn), seed=1000)
    obs, _ = env.reset(seed=1000)
    act, _ = NormalizedAgent(model, vn).predict(obs)
    assert act.shape == (6,) and np.all(np.abs(act) <= 1.0 + 1e-6)
    # 0.2 s at 1 kHz = 200 steps unless terminated; every reward is a finite penalty (<= 0), the
    # actions are in the box, and the return is the sum of the rewards
    assert res.length == 200 or res.terminated
    assert np.all(np.isfinite(res.rewards)) and np.all(res.rewards <= 0.0)
    assert np.all(np.abs(res.actions) <= 1.0 + 1e-6) and np.abs(res.actions).max() > 0.0
    assert res.episode_return == pytest.approx(float(np.sum(res.rewards)), rel=1e-9, abs=1e-12)
    env.close()
