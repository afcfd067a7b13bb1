"""agents.evaluate: ``--compare`` / ``--baseline`` with a hand-written controller of
``agents.baselines.HAND_WRITTEN_CONTROLLERS`` (the env kwargs it needs are added to the run's), and the
mean ± standard-error row of the ratio table over runs.

The references are independent rollouts through ``gymnasium.make`` with the RMSE computed here from the
info dicts (not through ``agents.metrics``).
"""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import mepam_env  # noqa: F401  (registers the env ids)

EPISODE_S = 0.4  # the ramp push reaches the wall well before 0.4 s, so the passivity controller acts


def _rollout(**kwargs) -> tuple[float, float]:
    """(force RMSE of felt - ideal in N, largest tdpc damping) of one zero-residual episode, seed 1000."""
    env = gym.make(mepam_env.ENV_ID, pose_source="vision", noise="paper", profile="ramp",
                   episode_length_s=EPISODE_S, **kwargs)
    try:
        env.reset(seed=1000)
        sq, damping, done = [], 0.0, False
        while not done:
            _, _, term, trunc, info = env.step(np.zeros(6, np.float32))
            e = np.asarray(info["wrench_felt"][:3], float) - np.asarray(info["wrench_ideal"][:3], float)
            sq.append(float(e @ e))
            damping = max(damping, float(np.max(info.get("passivity_damping", 0.0))))
            done = term or trunc
    finally:
        env.close()
    return float(np.sqrt(np.mean(sq))), damping


@pytest.mark.slow
def test_compare_tdpc_runs_the_passivity_controller_under_the_zero_residual(tmp_path):
    from agents.evaluate import main

    out = tmp_path / "e.json"
    assert main(["--baseline", "zero", "-p", "ramp", "-n", "1", "--episode-length-s", str(EPISODE_S),
                 "--compare", "tdpc", "--json", str(out)]) == 0
    res = json.loads(out.read_text())["results"][0]
    zero_ref, zero_damping = _rollout()
    tdpc_ref, tdpc_damping = _rollout(passivity_control="tdpc")
    assert zero_damping == 0.0 and tdpc_damping > 0.0  # the comparison is not vacuous: tdpc acted
    assert abs(tdpc_ref - zero_ref) > 1e-3 * zero_ref
    # deterministic episodes (same seed, same env): equal up to float summation order
    assert res["summary"]["ramp"]["force_rmse_n"] == pytest.approx(zero_ref, rel=1e-9)
    assert res["compare"]["ramp"]["force_rmse_n"] == pytest.approx(tdpc_ref, rel=1e-9)


@pytest.mark.slow
def test_baseline_tdpc_equals_the_env_built_with_passivity_control(tmp_path):
    from agents.evaluate import AgentSpec, evaluate, summarize_profiles

    spec = AgentSpec(baseline="tdpc")
    assert spec.env_kwargs["passivity_control"] == "tdpc"
    s = summarize_profiles(evaluate(spec, profiles=["ramp"], episodes=1, seed=1000, episode_length_s=EPISODE_S))
    assert s["ramp"]["force_rmse_n"] == pytest.approx(_rollout(passivity_control="tdpc")[0], rel=1e-9)


def test_compare_keeps_the_run_kwargs_and_adds_the_controllers():
    from agents.evaluate import AgentSpec

    run = AgentSpec(baseline="zero")
    run.env_kwargs = {"residual_gate": "contact", "residual_force_n": 1.0, "pose_source": "vision_predicted"}
    c = AgentSpec.compare("tdpc+handwritten", run)
    assert c.env_kwargs == {**run.env_kwargs, "passivity_control": "tdpc"}
    assert AgentSpec.compare("zero", run).env_kwargs == run.env_kwargs
    assert "passivity_control" not in run.env_kwargs  # the run's kwargs are not modified


def test_unknown_compare_name_is_one_line_naming_the_option_and_the_names(capsys):
    from agents.evaluate import main

    assert main(["--baseline", "zero", "--compare", "tdcp"]) == 2
    err = capsys.readouterr().err
    assert "--compare" in err and "tdpc+handwritten" in err and "'tdcp'" in err
    assert main(["--baseline", "passivity"]) == 2
    assert "--baseline" in capsys.readouterr().err


def test_ratio_table_mean_and_standard_error_over_runs():
    from agents.evaluate import ratio_table

    per_run = {"a": {"ramp": {"force_rmse_n": 1.0}}, "b": {"ramp": {"force_rmse_n": 0.5}},
               "c": {"ramp": {"force_rmse_n": 0.6}}}
    cmp = {k: {"ramp": {"force_rmse_n": 2.0}} for k in per_run}
    text = ratio_table(per_run, cmp, "tdpc")
    r = np.array([0.5, 0.25, 0.3])  # the ratios, by hand
    se = np.sqrt(np.sum((r - r.mean()) ** 2) / 2) / np.sqrt(3)
    assert f"| mean ± SE | {r.mean():.3f} ± {se:.3f} |" in text
    assert f"| mean ± std | {r.mean():.3f} ± {np.sqrt(np.mean((r - r.mean()) ** 2)):.3f} |" in text
