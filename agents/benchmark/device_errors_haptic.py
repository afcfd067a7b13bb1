"""The haptic consequence of device errors: a stiff wall rendered through each pose source.

``python -m agents.benchmark device-errors --haptic``: the ``wall`` mode's static push
(:func:`agents.benchmark.wall.wall_episode`: floor ``--gap`` 1 mm below the start centroid, K =
2,000 N/m, b = the passivity margin times K T / 2, the user pushes 0 -> 3 N over 0.5 s and holds,
zero residual) on devices with ``device_errors="none"`` and ``"typical"`` (device k drawn from seed
k, the same device for every source). Per source: felt-vs-ideal force RMSE (|felt - ideal| of the
force vector over the whole episode, the ideal being the wall at the TRUE pose), the settled
normal-force error (mean of the last 0.5 s), the mean estimation error and the largest energy the
loop created (``max(0, max_t G)`` of :mod:`.traces`), median over the devices whose episode ran to
the end (``terminated`` counts the others: e.g. the vision estimator's integrity gate rejecting a
true device's lines, so the source holds its estimate until the estimator timeout).
"""

from __future__ import annotations

import numpy as np

from mepam_env.haptics import DEFAULT_CONTROL_DT_S, PASSIVITY_MARGIN, passivity_min_damping

from . import report as R
from .traces import energy_created_j, window_mean
from .wall import SETTLE_WINDOW_S, wall_episode

HAPTIC_SOURCES = (
    ("oracle", {"pose_source": "oracle"}),
    ("encoder", {"pose_source": "encoder"}),
    ("vision paper", {"pose_source": "vision", "noise": "paper"}),
    ("vision gauss 0.3 px", {"pose_source": "vision", "noise": ("gaussian", 0.3)}),
    ("vision_fused paper", {"pose_source": "vision_fused", "noise": "paper"}),
)


def haptic_rows(devices: int = 5, episode_s: float = 1.5, gap_m: float = 1e-3,
                presets=("none", "typical"), sources=None) -> list[dict]:
    k = 2000.0
    b = PASSIVITY_MARGIN * passivity_min_damping(k, DEFAULT_CONTROL_DT_S)
    rows = []
    for preset in presets:
        for label, kw in R.progress([s for s in HAPTIC_SOURCES if sources is None or s[0] in sources],
                                    f"haptic {preset}"):
            per = []
            for seed in range(devices if preset != "none" or isinstance(kw.get("noise"), tuple) else 1):
                ep = wall_episode(k, b, gap_m, kw, {"peak_force_n": 3.0, "ramp_s": 0.5}, episode_s, seed,
                                  device_errors=preset)
                res = ep["result"]
                fe = np.linalg.norm(res.force_error, axis=1)
                felt = window_mean(ep["t"], ep["felt_n"], SETTLE_WINDOW_S)
                ideal = window_mean(ep["t"], ep["ideal_n"], SETTLE_WINDOW_S)
                per.append({"rmse_n": float(np.sqrt(np.mean(fe ** 2))), "settled_err_n": float(felt - ideal),
                            "est_mm": float(res.estimation_error_m.mean() * 1e3),
                            "energy_mj": energy_created_j(ep["energy_j"]) * 1e3,
                            "terminated": bool(res.terminated)})
            full = [p for p in per if not p["terminated"]] or per  # medians over the episodes that ran out
            rows.append({"device_errors": preset, "source": label, "devices": len(per),
                         **{key: float(np.median([p[key] for p in full])) for key in
                            ("rmse_n", "settled_err_n", "est_mm", "energy_mj")},
                         "rmse_max_n": float(max(p["rmse_n"] for p in full)),
                         "energy_max_mj": float(max(p["energy_mj"] for p in full)),
                         "terminated": sum(p["terminated"] for p in per)})
    return rows


HEADERS = ("device_errors", "source", "devices", "force RMSE felt-ideal (N) median", "max (N)",
           "settled F_n error (N)", "est. error (mm)", "energy created (mJ) median", "max (mJ)", "terminated")


def haptic_table(rows: list[dict]) -> str:
    return R.markdown_table(HEADERS, [[r["device_errors"], r["source"], r["devices"], f"{r['rmse_n']:.4f}",
                                       f"{r['rmse_max_n']:.4f}", f"{r['settled_err_n']:+.4f}", f"{r['est_mm']:.4f}",
                                       f"{r['energy_mj']:.4f}", f"{r['energy_max_mj']:.4f}", r["terminated"]]
                                      for r in rows])
