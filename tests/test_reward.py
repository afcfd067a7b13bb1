"""The transparency reward of MEPaM-Haptic-v0 against hand computations (DESIGN.md section 6).

Expected values are computed here from the definitions, never from the env's own
wrench or reward code:

* the ideal wrench is the plane wall's unilateral spring-damper evaluated at the
  TRUE centroid and twist read from MuJoCo (``sim.physics.platform_pose()``,
  ``.centroid_twist()``): ``d = (p0 - c) . n``, ``f = max(0, K d - b v . n)`` while
  ``d > 0``, force ``f n`` at the centroid, no moment (haptics docstring);
* the centroid is ``B_1 + R (B_1 + B_2 + B_3) / 3`` in F4 with the vertices of
  DESIGN.md section 3 (``(0,0,0)``, ``(d3,0,0)``, ``(d3/2, sqrt(3) d3/2, 0)``);
* ``reward_transparency = -w_t (|df|^2 / fs^2 + |dm|^2 / ms^2)``,
  ``reward_action = -w_a |a|^2`` (env docstring).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mepam_env.env import MEPaMHapticEnv, RewardConfig

# Distinct, non-unit weights and scales so that a swapped scale, a missing square
# or a wrong weight changes the reward by a factor far from 1.
CFG = dict(w_transparency=2.5, w_action=0.3, force_scale_n=0.7, moment_scale_nm=0.03)


def centroid_by_hand(pose, d3: float) -> np.ndarray:
    local = np.array([0.5 * d3, math.sqrt(3.0) / 6.0 * d3, 0.0])  # mean of the three vertices in F4
    return np.asarray(pose.position) + np.asarray(pose.rotation) @ local


def wall_wrench_by_hand(point, normal, k, b, c, v) -> np.ndarray:
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    d = float((np.asarray(point) - c) @ n)
    out = np.zeros(6)
    if d > 0.0:
        f = k * d - b * float(v @ n)
        if f > 0.0:
            out[:3] = f * n
    return out


def reward_by_hand(felt, ideal, a, cfg):
    df, dm = felt[:3] - ideal[:3], felt[3:] - ideal[3:]
    rt = -cfg["w_transparency"] * (df @ df / cfg["force_scale_n"] ** 2 + dm @ dm / cfg["moment_scale_nm"] ** 2)
    ra = -cfg["w_action"] * float(a @ a)
    return rt, ra, float(np.linalg.norm(df)), float(np.linalg.norm(dm))


@pytest.fixture(scope="module")
def wall_rollout():
    """A vision-source episode pushing into the floor wall, with the truth recorded after each step."""
    env = MEPaMHapticEnv(task="wall", profile="push_into_wall", pose_source="vision", reward=CFG,
                         episode_length_s=1.0)
    env.reset(seed=3)
    wall = env.unwrapped.scenario.venv
    rng = np.random.default_rng(2024)
    rows = []
    for _ in range(700):
        a = rng.uniform(-1.0, 1.0, 6).astype(np.float32)
        _, r, term, trunc, info = env.step(a)
        phys = env.unwrapped.sim.physics
        rows.append(dict(a=a.astype(np.float64), r=r, info=info, pose=phys.platform_pose(),
                         twist=phys.centroid_twist().copy(), felt_now=phys.felt_wrench().copy()))
        if term or trunc:
            break
    env.close()
    return wall, env.params.platform_side_m, rows


def test_ideal_wrench_is_the_wall_at_the_true_pose(wall_rollout):
    wall, d3, rows = wall_rollout
    assert (wall.point_m, wall.normal) == ((0.0, 0.0, 0.17), (0.0, 0.0, 1.0))
    n_contact = n_discriminating = 0
    for row in rows:
        c = centroid_by_hand(row["pose"], d3)
        expected = wall_wrench_by_hand(wall.point_m, wall.normal, wall.stiffness_n_per_m, wall.damping_ns_per_m,
                                       c, row["twist"][:3])
        # same float formula on the same inputs: only rounding (|f| <= ~10 N -> 1e-12 N)
        np.testing.assert_allclose(row["info"]["wrench_ideal"], expected, rtol=0, atol=1e-9)
        if expected[2] > 0.0:
            n_contact += 1
            # the wall at the ESTIMATED pose differs: the test would catch an ideal computed from X_hat
            est = row["info"]["pose_estimate"]
            at_est = wall_wrench_by_hand(wall.point_m, wall.normal, wall.stiffness_n_per_m, wall.damping_ns_per_m,
                                         centroid_by_hand(est, d3), row["twist"][:3])
            n_discriminating += abs(at_est[2] - expected[2]) > 1e-6
    assert n_contact >= 20, "the episode must press into the wall"
    assert n_discriminating >= n_contact // 2


def test_every_reward_term_matches_the_hand_computation(wall_rollout):
    _, _, rows = wall_rollout
    nonzero_f = 0
    for row in rows:
        info = row["info"]
        np.testing.assert_allclose(info["wrench_felt"], row["felt_now"], rtol=0, atol=1e-12)
        rt, ra, fe, me = reward_by_hand(info["wrench_felt"], info["wrench_ideal"], row["a"], CFG)
        # sums of a few squares of O(1) numbers: relative rounding ~1e-15
        assert info["reward_transparency"] == pytest.approx(rt, rel=1e-12, abs=1e-15)
        assert info["reward_action"] == pytest.approx(ra, rel=1e-12, abs=1e-15)
        assert info["force_error_n"] == pytest.approx(fe, rel=1e-12, abs=1e-15)
        assert info["moment_error_nm"] == pytest.approx(me, rel=1e-12, abs=1e-15)
        assert row["r"] == pytest.approx(rt + ra, rel=1e-12, abs=1e-15)
        assert row["r"] <= 0.0 and info["reward_transparency"] <= 0.0 and info["reward_action"] < 0.0
        nonzero_f += fe > 1e-3 and me > 1e-5
    assert nonzero_f > len(rows) // 2  # both error terms are exercised, not just zeros


@pytest.mark.parametrize("cfg", [CFG, dict(w_transparency=1.0, w_action=0.0, force_scale_n=2.0, moment_scale_nm=0.5)])
def test_terms_hand_values(cfg):
    rc = RewardConfig(**cfg)
    ideal = np.array([1.0, -2.0, 0.5, 0.01, 0.0, -0.02])
    felt = ideal + np.array([3.0, 4.0, 0.0, 0.0, 0.03, 0.04])  # |df| = 5 N, |dm| = 0.05 N m
    a = np.array([0.5, -0.5, 0.0, 1.0, 0.0, 0.0])  # |a|^2 = 1.5
    t = rc.terms(felt, ideal, a)
    w_t, w_a, fs, ms = cfg["w_transparency"], cfg["w_action"], cfg["force_scale_n"], cfg["moment_scale_nm"]
    assert t["force_error_n"] == pytest.approx(5.0, rel=1e-14)
    assert t["moment_error_nm"] == pytest.approx(0.05, rel=1e-14)
    assert t["reward_transparency"] == pytest.approx(-w_t * (25.0 / fs**2 + 0.0025 / ms**2), rel=1e-14)
    assert t["reward_action"] == pytest.approx(-w_a * 1.5, rel=1e-14, abs=0.0)
    assert t["reward"] == pytest.approx(t["reward_transparency"] + t["reward_action"], rel=1e-14)


def test_terms_sign_power_and_scale():
    rc = RewardConfig(**CFG)
    rng = np.random.default_rng(7)
    ideal = rng.normal(size=6)
    e = rng.normal(size=6)
    a = rng.uniform(-1, 1, 6)
    zero = np.zeros(6)
    base = rc.terms(ideal + e, ideal, a)
    # quadratic: doubling the error multiplies the penalty by exactly 4 (not 2, not 8)
    assert rc.terms(ideal + 2 * e, ideal, a)["reward_transparency"] == pytest.approx(4 * base["reward_transparency"])
    assert rc.terms(ideal, ideal, 2 * a)["reward_action"] == pytest.approx(4 * base["reward_action"])
    # symmetric in the sign of the error, penalties (<= 0), zero at perfect transparency
    assert rc.terms(ideal - e, ideal, -a)["reward"] == pytest.approx(base["reward"])
    assert base["reward_transparency"] < 0.0 and base["reward_action"] < 0.0
    assert rc.terms(ideal, ideal, zero)["reward"] == 0.0
    # each scale divides its own block only: force-only error ignores the moment scale and vice versa
    ef = np.r_[e[:3], 0, 0, 0]
    em = np.r_[0, 0, 0, e[3:]]
    for s_name, err, block in (("force_scale_n", ef, e[:3]), ("moment_scale_nm", em, e[3:])):
        other = RewardConfig(**{**CFG, s_name: 2 * CFG[s_name]})
        rt = rc.terms(ideal + err, ideal, zero)["reward_transparency"]
        assert rt == pytest.approx(-CFG["w_transparency"] * block @ block / CFG[s_name] ** 2)
        assert other.terms(ideal + err, ideal, zero)["reward_transparency"] == pytest.approx(rt / 4)
        swap = "moment_scale_nm" if s_name == "force_scale_n" else "force_scale_n"
        untouched = RewardConfig(**{**CFG, swap: 3 * CFG[swap]})
        assert untouched.terms(ideal + err, ideal, zero)["reward_transparency"] == pytest.approx(rt)
    # the weights scale linearly
    w2 = RewardConfig(**{**CFG, "w_transparency": 2 * CFG["w_transparency"], "w_action": 3 * CFG["w_action"]})
    t2 = w2.terms(ideal + e, ideal, a)
    assert t2["reward_transparency"] == pytest.approx(2 * base["reward_transparency"])
    assert t2["reward_action"] == pytest.approx(3 * base["reward_action"])


@pytest.mark.parametrize("field", ["w_transparency", "w_action", "force_scale_n", "moment_scale_nm"])
@pytest.mark.parametrize("bad", [-1.0, float("nan"), float("inf"), "1"])
def test_reward_config_rejects_bad_values_naming_the_field(field, bad):
    with pytest.raises(ValueError, match=field):
        RewardConfig(**{field: bad})


@pytest.mark.parametrize("field", ["force_scale_n", "moment_scale_nm"])
def test_reward_config_rejects_zero_scales(field):
    with pytest.raises(ValueError, match=field):
        RewardConfig(**{field: 0.0})


@pytest.mark.parametrize("field", ["w_transparency", "w_action"])
def test_reward_config_accepts_zero_weights(field):
    rc = RewardConfig(**{field: 0.0})
    t = rc.terms(np.ones(6), np.zeros(6), np.ones(6))
    assert t["reward_transparency" if field == "w_transparency" else "reward_action"] == 0.0


def test_env_accepts_reward_dict_and_rejects_bad_one():
    assert MEPaMHapticEnv(reward=CFG, pose_source="oracle").reward_config == RewardConfig(**CFG)
    with pytest.raises(ValueError, match="force_scale_n"):
        MEPaMHapticEnv(reward=dict(force_scale_n=-1.0), pose_source="oracle")


def test_assigned_reward_config_acts_at_the_next_step():
    """``env.reward_config = RewardConfig(...)`` after construction: the next steps' reward terms are the
    first env's (same seed, same actions) scaled by the weight ratios (each term is linear in its weight;
    relative 1e-12), and a non-RewardConfig is refused naming the attribute."""
    a_env, b_env = (MEPaMHapticEnv(pose_source="oracle", task="wall", profile="push_into_wall") for _ in range(2))
    base = a_env.reward_config
    b_env.reward_config = RewardConfig(w_transparency=3.0 * base.w_transparency, w_action=0.5 * base.w_action,
                                       force_scale_n=base.force_scale_n, moment_scale_nm=base.moment_scale_nm)
    a_env.reset(seed=4)
    b_env.reset(seed=4)
    rng = np.random.default_rng(4)
    seen_t = seen_a = False
    for _ in range(300):
        act = rng.uniform(-1.0, 1.0, 6).astype(np.float32)
        _, ra, *_, ia = a_env.step(act)
        _, rb, *_, ib = b_env.step(act)
        assert ib["reward_transparency"] == pytest.approx(3.0 * ia["reward_transparency"], rel=1e-12, abs=1e-300)
        assert ib["reward_action"] == pytest.approx(0.5 * ia["reward_action"], rel=1e-12, abs=1e-300)
        assert rb == pytest.approx(ib["reward_transparency"] + ib["reward_action"], rel=1e-12, abs=1e-300)
        seen_t |= ia["reward_transparency"] < 0.0
        seen_a |= ia["reward_action"] < 0.0
    assert seen_t and seen_a
    with pytest.raises(ValueError, match="reward_config"):
        a_env.reward_config = {"w_action": 1.0}
    a_env.close()
    b_env.close()


def test_terms_property_any_vectors():
    """Property (hypothesis, derandomized so runs are reproducible): the terms equal the hand formula
    for any finite wrenches, actions and positive configs (relative 1e-12: a few squares summed)."""
    from hypothesis import given, settings
    from hypothesis import strategies as st
    from hypothesis.extra.numpy import arrays

    vec = arrays(np.float64, 6, elements=st.floats(-50, 50, allow_nan=False, width=64))
    pos = st.floats(1e-3, 1e3)

    @settings(max_examples=100, deadline=None, derandomize=True, database=None)
    @given(felt=vec, ideal=vec, a=vec, w_t=pos, w_a=pos, fs=pos, ms=pos)
    def check(felt, ideal, a, w_t, w_a, fs, ms):
        cfg = dict(w_transparency=w_t, w_action=w_a, force_scale_n=fs, moment_scale_nm=ms)
        t = RewardConfig(**cfg).terms(felt, ideal, a)
        rt, ra, fe, me = reward_by_hand(felt, ideal, a, cfg)
        assert t["reward_transparency"] == pytest.approx(rt, rel=1e-12, abs=1e-300)
        assert t["reward_action"] == pytest.approx(ra, rel=1e-12, abs=1e-300)
        assert t["force_error_n"] == pytest.approx(fe, rel=1e-12, abs=1e-300)
        assert t["moment_error_nm"] == pytest.approx(me, rel=1e-12, abs=1e-300)
        assert t["reward"] <= 0.0

    check()


def test_default_transparency_term_is_the_squared_error_in_units_of_the_scales():
    """The env docstring: with the defaults the transparency term is the squared force error in units
    of ``force_scale_n`` (1 N), plus the squared moment error in units of ``moment_scale_nm``
    (0.05 N m): a 1 N force error alone gives -1, a 0.05 N m moment error alone -1."""
    rc = RewardConfig()
    ideal = np.zeros(6)
    for err, expected in (([1.0, 0, 0, 0, 0, 0], -1.0), ([0, 0.6, 0.8, 0, 0, 0], -1.0),
                          ([0, 0, 0, 0, 0.05, 0], -1.0), ([2.0, 0, 0, 0, 0, 0.1], -8.0)):
        t = rc.terms(np.array(err, dtype=float), ideal, np.zeros(6))
        assert t["reward_transparency"] == pytest.approx(expected, rel=1e-12)
