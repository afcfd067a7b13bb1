"""The Z-width theory of the camera paths (``agents/benchmark/zwidth_theory.py``, ``docs/zwidth.md``):
low-frequency delays against their closed forms, the alpha-beta predictor's baseband response against
the predictor code (``mepam_env.control.predicted.PredictedPose``) driven by noise-free frames, and the
``lead_s`` parameter's validation. Pure numerics: no physics steps."""

from __future__ import annotations

import numpy as np
import pytest

from agents.benchmark.zwidth_theory import estimate_response, kmax_band, kmax_theory
from mepam_env.control.predicted import PredictedPose, PredictorParams, alpha_beta_gains
from mepam_env.control.sources import VisionPose
from mepam_env.kinematics import home_pose
from mepam_env.params import DEFAULT_PARAMS
from mepam_env.pose import Pose
from mepam_env.vision.camera import DEFAULT_CAMERA

T, TC, L = 1e-3, 4e-3, 4e-3


def _delay_s(path, **kw):
    """Low-frequency delay d of H_0 = e^{-j w d} + O(w^2): -Re[H_0 / (j w)] at w -> 0 (first order)."""
    w = 1e-3
    return float(-(estimate_response(w, path, **kw)[0] / (1j * w)).real)


def test_low_frequency_delays_of_the_estimate_paths():
    """Sample: one step (T). Held frames: T + L + mean age within the frame, (TC - T)/2. Predicted by any
    stable alpha-beta tracker: T - lead (the tracker is exact on ramps, so the latency cancels)."""
    assert _delay_s("sample") == pytest.approx(T, rel=1e-6)
    assert _delay_s("held") == pytest.approx(T + L + (TC - T) / 2, rel=1e-6)
    for gains in ((1.0, 1.0), alpha_beta_gains(2.0, 1e-6, TC), alpha_beta_gains(2.0, 4e-4, TC)):
        assert _delay_s("predicted", gains=gains) == pytest.approx(T, rel=1e-4)
        assert _delay_s("predicted", gains=gains, lead_s=0.5e-3) == pytest.approx(0.5e-3, rel=1e-4)


def test_band_boundary_of_the_one_step_path_is_the_low_frequency_theory():
    """For the sampled path the band condition up to sqrt(K/m) gives (b + B) / T up to the O((w T)^2)
    terms: at B = 2 and 10 N s/m, w T <= 0.14 at the boundary, so within 1 %; held frames 6.5x lower."""
    b, m = 0.216, 0.54
    for bv in (2.0, 10.0):
        assert kmax_band(b, bv, m, "sample") == pytest.approx(kmax_theory(b, bv, T), rel=0.01)
    held = kmax_band(b, 2.0, m, "held")
    assert held == pytest.approx(kmax_theory(b, 2.0, T + L + (TC - T) / 2), rel=0.01)


@pytest.mark.parametrize("lead_s", [0.0, 1e-3])
def test_predictor_code_has_the_theorys_baseband_response(lead_s):
    """A 10 Hz, 0.1 mm vertical motion seen by noise-free 250 Hz / 4 ms frames: the vertical position of
    B_1 that ``PredictedPose`` holds at each 1 kHz step, over 4 periods after a 0.2 s transient, has the
    baseband (10 Hz) Fourier coefficient ``H_0`` of :func:`estimate_response` (no read lag: the truth is
    given directly). Window: whole periods of the motion and of the frame grid, so the aliased
    harmonics (10 +- 250 k Hz) do not leak into it; tolerance 1e-4 of |H_0| (transient 0.78^50 ~ 3e-6,
    closed-form estimates exact to ~1e-12 m)."""
    f, amp = 10.0, 1e-4
    h = home_pose(DEFAULT_PARAMS)
    inner = VisionPose(DEFAULT_PARAMS, DEFAULT_CAMERA, 250.0, L, "none")
    std = (1e-6, 1e-5)
    src = PredictedPose(inner, std, PredictorParams(lead_s=lead_s))
    src.reset(h, None, 0.0, np.random.default_rng(0))
    p0 = src.vertices[0, 2]
    ts, zs = [], []
    for k in range(1, 601):
        t = k * T
        truth = Pose.unchecked(h.position + np.array([0.0, 0.0, amp * np.sin(2 * np.pi * f * t)]), h.rotation)
        src.update(t, truth, None)
        if t > 0.2 + 1e-9:
            ts.append(t)
            zs.append(src.vertices[0, 2] - p0)
    ts, zs = np.array(ts), np.array(zs)
    w = 2 * np.pi * f
    # sin(w t) = Im e^{j w t}: the coefficient of e^{j w t} in zs is amp * H_0 / (2 j)
    c = 2.0 * np.mean(zs * np.exp(-1j * w * ts))  # = amp * H_0 / j  ->  H_0 = 1j * c / amp
    measured = 1j * c / amp
    theory = estimate_response(w, "predicted", gains=alpha_beta_gains(2.0, std[0], TC), lead_s=lead_s,
                               read_lag_s=0.0)[0]
    assert abs(measured - theory) < 1e-4 * abs(theory)
    # and a wrong timing model would miss it: ages one step shorter change H_0 by ~w T = 6e-2
    wrong = estimate_response(w, "predicted", gains=alpha_beta_gains(2.0, std[0], TC), lead_s=lead_s,
                              read_lag_s=0.0, latency_s=L - T)[0]
    assert abs(measured - wrong) > 1e-2 * abs(theory)


@pytest.mark.parametrize("bad", [-1e-3, 0.5, float("nan")])
def test_lead_is_validated(bad):
    with pytest.raises(ValueError, match="lead_s"):
        PredictorParams(lead_s=bad)


def test_rig_predictor_override_and_its_bad_input():
    """``Rig(..., predictor=...)`` rebuilds the predicted source over the env's own camera source with the
    given lead; on a source that is not predicted it names the problem."""
    from agents.benchmark.zwidth_protocol import HANDS, SOURCES, Rig

    rig = Rig(SOURCES["predicted none"], "zero", HANDS["default"], predictor=PredictorParams(lead_s=1e-3))
    src = rig.env.source
    assert isinstance(src, PredictedPose) and src.predictor_params.lead_s == 1e-3
    assert isinstance(src.inner, VisionPose) and src.inner.noise == "none"
    rig.close()
    with pytest.raises(ValueError, match="vision\\*_predicted"):
        Rig(SOURCES["oracle"], "zero", HANDS["default"], predictor=PredictorParams(lead_s=1e-3))


def test_target_summary_compares_the_best_vision_only_row_with_the_encoders():
    from agents.benchmark.zwidth import target_summary

    def row(src, ctrl, k):
        return {"device": "none", "source": src, "controller": ctrl, "hand": "default", "kmax_2": k}

    rows = [row("encoder", "zero", 2000.0), row("encoder", "damping", 5000.0), row("vision paper", "damping", 400.0),
            row("predicted none", "damping", 3000.0), row("predicted none", "tdpc", 20000.0)]
    line, with_pc = target_summary(rows, k_top=20000.0)
    assert "predicted none / damping 3,000" in line and "encoder / damping 5,000" in line and "60 %" in line
    assert "(met" in line  # tdpc is left out of the first line: its 20,000 would read as 400 %
    assert "with passivity control" in with_pc and "predicted none / tdpc >= 20,000" in with_pc
    assert "400 %" in with_pc and "within the grid" not in with_pc  # the encoder's 5,000 is below the top
    capped = target_summary(rows + [row("encoder", "tdpc", 20000.0)], k_top=20000.0)[1]
    assert "encoder / tdpc >= 20,000" in capped and "100 % within the grid" in capped
    (line,) = target_summary([r for r in rows if r["source"] != "predicted none"])
    assert "8 %" in line and "(missed" in line
    typical = [dict(r, device="typical") for r in (row("encoder", "damping", 16000.0),
                                                   row("predicted none", "damping", 4000.0))]
    lines = target_summary(rows + typical)  # each device setting against its own encoder row
    assert len(lines) == 3 and "(none device" in lines[0] and "(typical device" in lines[2]
    assert "encoder / damping 16,000" in lines[2] and "25 %" in lines[2] and "(missed" in lines[2]


def test_kmax_csv_round_trip_for_replotting(tmp_path):
    """``zwidth_plots.read_kmax_csv`` reads back what ``zwidth`` writes (``report.write_csv``): each K_max as
    the float written, a curve left blank left out, the B values from the column names (the tied curve
    ``K T/2`` not among them); re-plotting writes one PNG per controller x hand."""
    from agents.benchmark import report as R
    from agents.benchmark.zwidth_plots import plot_zwidth, read_kmax_csv

    keys = ["kmax_0", "kmax_2", "kmax_10", "kmax_K T/2"]
    rows = [["none", "encoder", "zero", "default", 46, 1.5, 729.27, 2199.21, 8270.37, 1414.21],
            ["typical", "vision paper", "damping", "firm", 7, 2.0, "", 1134.0, "", ""]]
    R.write_csv(tmp_path / "kmax.csv", ["device", "source", "controller", "hand", "evaluations", "cpu_s"] + keys, rows)
    got, b_values = read_kmax_csv(tmp_path / "kmax.csv")
    assert b_values == [0.0, 2.0, 10.0]
    assert got[0] == {"device": "none", "source": "encoder", "controller": "zero", "hand": "default",
                      "kmax_0": 729.27, "kmax_2": 2199.21, "kmax_10": 8270.37, "kmax_K T/2": 1414.21}
    assert got[1] == {"device": "typical", "source": "vision paper", "controller": "damping", "hand": "firm",
                      "kmax_2": 1134.0}
    paths = plot_zwidth(got, b_values, tmp_path)
    assert sorted(p.name for p in paths) == ["zwidth_damping_firm.png", "zwidth_zero_default.png"]
    assert all(p.stat().st_size > 1000 for p in paths)


def test_replot_pools_runs_split_by_controller_for_the_target_lines(tmp_path, capsys):
    """``python -m agents.benchmark.zwidth_plots A B --no-plots``: the rows of both runs go into one
    target summary (the encoder's row from one run, the vision row from the other)."""
    from agents.benchmark import report as R
    from agents.benchmark.zwidth_plots import main

    head = ["device", "source", "controller", "hand", "evaluations", "cpu_s", "kmax_2"]
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    R.write_csv(tmp_path / "a" / "kmax.csv", head, [["none", "encoder", "damping", "default", 7, 1.0, 5318.3]])
    R.write_csv(tmp_path / "b" / "kmax.csv", head, [["none", "predicted none", "tdpc", "default", 2, 1.0, 20000.0],
                                                   ["none", "predicted none", "damping", "default", 7, 1.0, 3420.0]])
    assert main([str(tmp_path / "a"), str(tmp_path / "b"), "--no-plots"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 2 and "predicted none / damping 3,420" in lines[0] and "64 %" in lines[0]
    assert "with passivity control" in lines[1] and "predicted none / tdpc >= 20,000" in lines[1]
    assert "376 %" in lines[1]  # against the encoder's 5,318 from the other run
    with pytest.raises(SystemExit):
        main([str(tmp_path / "missing"), "--no-plots"])
