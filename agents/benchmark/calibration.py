"""``calibration`` mode: calibrate true devices from their own camera, encoder + FK before / after.

For each case (``leg-chain``: typical geometry of the legs, leg directions, encoder offsets and
14-bit resolution, perfect camera, nominal platform; ``typical, perfect camera``: every typical
class but the camera's; ``typical``: the full preset, camera, platform, belts, backlash and
clearances included) and each observation source (``none``: exact
lines of the true legs; ``paper``: the paper's 1-px model; ``gauss0.3``: Gaussian 0.3 px;
``image``: frames rendered at 2048 x 1536 and extracted, :mod:`.calibration_data`), over
``--devices`` devices (device k from seed k, the same for every source): ``--poses`` static
calibration poses -> :func:`mepam_env.calibration.calibrate`; then encoder + FK on ``--test-poses``
other poses: the handle (centroid) position error with the nominal model (before) and with the
calibrated one (after), median per device; the table gives the median over devices of before,
after and after / before (target <= 0.2 for leg-chain errors), the identification's rank and
condition number, and how many devices were identified. The round trip (leg-chain errors without
quantisation, exact lines): largest error of any identified parameter against the truth.

Outputs (``--out``): ``calibration.md``, ``calibration.csv``, ``calibration.png`` (before/after per
device), ``summary.json``. The ``image`` source (~50 frames a device) writes
``partial_<case>_image.json`` after every device; ``--resume`` keeps those devices and runs the rest
(kill and restart freely), and ``--resume --image-devices N`` with N devices already done prints the
table of those N at once.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from mepam_env.calibration import CalibrationData, calibrate
from mepam_env.calibration.leg_model import FREE, PARAM_NAMES, leg_vector
from mepam_env.device import Encoders, true_edge_lines
from mepam_env.device.errors import ERROR_CLASSES, PRESETS
from mepam_env.kinematics import KinematicsError, forward_kinematics, inverse_kinematics, sample_workspace_poses

from . import report as R
from .calibration_data import DevicePoses

TYPICAL = PRESETS["typical"]
CASES = {
    "leg-chain": TYPICAL.only("leg_chain", "leg_direction", "encoder_offset", "encoder_resolution"),
    "typical, perfect camera": TYPICAL.only(*[c for c in ERROR_CLASSES if not c.startswith("camera")]),
    "typical": TYPICAL,
}
SOURCES = ("none", "paper", "gauss0.3", "image")


def _centroid_error(x, truth, geometry, true_geometry) -> float:
    return float(np.linalg.norm(x.centroid(geometry) - truth.centroid(true_geometry)))


def device_result(errors, seed: int, sources, n_cal: int, n_test: int) -> dict[str, dict]:
    """Per source: calibration result and before/after errors of one device."""
    dev = errors.sample(np.random.default_rng(seed))
    obs = DevicePoses(dev, need_sim="image" in sources)
    rng = np.random.default_rng(50_000 + seed)
    cal_poses = sample_workspace_poses(np.random.default_rng(1_000 + seed), n_cal)
    test_poses = sample_workspace_poses(np.random.default_rng(5_000 + seed), n_test)
    q_cal, lines = [], {s: [] for s in sources}
    for pose in cal_poses:
        o = obs.observe(pose, tuple(sources), rng)
        if o is None:
            continue
        q_cal.append(o[0])
        for s in sources:
            lines[s].append(o[2][s])
    tests = []
    for pose in test_poses:
        o = obs.observe(pose, (), rng)
        if o is not None:
            tests.append((o[0], o[1]))
    obs.close()
    nom = dev.nominal
    before = []
    for r, truth in tests:
        try:
            before.append(_centroid_error(forward_kinematics(r, nom, near=truth), truth, nom, dev.geometry))
        except KinematicsError:
            before.append(math.nan)
    out = {}
    for s in sources:
        keep = [k for k, ln in enumerate(lines[s]) if ln is not None]
        data = CalibrationData.from_lines(np.array(q_cal)[keep], np.array([lines[s][k] for k in keep]),
                                          dev.nominal_camera, nom)
        cal = calibrate(data, nom)
        after = []
        for r, truth in tests:
            try:
                after.append(_centroid_error(cal.forward(r, near=truth), truth, cal.geometry, dev.geometry))
            except KinematicsError:
                after.append(math.nan)
        out[s] = {"before_m": float(np.nanmedian(before)), "after_m": float(np.nanmedian(after)),
                  "after_p90_m": float(np.nanpercentile(after, 90)), "n_cal": data.n_poses,
                  "ok": cal.ok, "rank": min(f.rank for f in cal.legs), "rank_all": max(f.rank_all for f in cal.legs),
                  "cond": max(f.condition for f in cal.legs)}
    return out


def round_trip(n_devices: int, n_cal: int) -> dict:
    """Leg-chain errors, ideal encoders, exact lines: max |identified - true| of the free parameters
    (``w_z`` compared with ``w_z + (r - r_nom) sin(tilt)``, what the data determine since ``r`` is fixed)."""
    errors = TYPICAL.only("leg_chain", "leg_direction", "encoder_offset")
    worst, worst_name, worst_std = 0.0, "", 0.0
    for k in range(n_devices):
        dev = errors.sample(np.random.default_rng(k))
        enc = Encoders(dev)
        q, ln = [], []
        for pose in sample_workspace_poses(np.random.default_rng(1_000 + k), n_cal):
            try:
                qt = inverse_kinematics(pose, dev.geometry)
            except KinematicsError:
                continue
            q.append(enc.read(qt).copy())
            ln.append(true_edge_lines(dev, pose))
        cal = calibrate(CalibrationData.from_lines(q, ln, dev.nominal_camera, dev.nominal), dev.nominal)
        for i, fit in enumerate(cal.legs):
            truth = leg_vector(dev.geometry.legs[i], dev.encoder_offsets_rad[2 * i:2 * i + 2])
            truth[4] += (truth[0] - fit.params[0]) * math.sin(truth[2])
            err = np.abs(fit.params - truth)
            for j in FREE:
                if err[j] > worst:
                    worst, worst_name, worst_std = float(err[j]), PARAM_NAMES[j], float(fit.std_errors[j])
    return {"max_param_error": worst, "parameter": worst_name, "its_std_error": worst_std, "devices": n_devices}


def _load_partial(path: Path, n_cal: int, n_test: int) -> list[dict]:
    """Image-source results of devices 0, 1, ... already in ``path`` (``--resume``), if they were run
    with the same numbers of poses; [] otherwise."""
    if not path.exists():
        return []
    saved = json.loads(path.read_text())
    if not isinstance(saved, dict) or saved.get("poses") != n_cal or saved.get("test_poses") != n_test:
        print(f"{path.name}: other pose counts, not resumed", flush=True)
        return []
    print(f"{path.name}: resuming after {len(saved['devices'])} devices", flush=True)
    return list(saved["devices"])


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("results/calibration"), help="output directory")
    parser.add_argument("--devices", type=int, default=20)
    parser.add_argument("--poses", type=int, default=50, help="calibration poses per device")
    parser.add_argument("--test-poses", type=int, default=50, help="evaluation poses per device")
    parser.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    parser.add_argument("--sources", nargs="+", default=["none", "paper", "gauss0.3"], choices=SOURCES,
                        help="observation sources ('image': 2048 x 1536 renders, ~1.3 s per frame here)")
    parser.add_argument("--image-devices", type=int, default=None,
                        help="devices for the 'image' source (default: --devices)")
    parser.add_argument("--quick", action="store_true", help="3 devices x 20 poses")
    parser.add_argument("--resume", action="store_true",
                        help="image source: keep the devices already in partial_<case>_image.json (written after "
                             "every device) and run the rest")


def run(args: argparse.Namespace) -> int:
    n_dev, n_cal, n_test = (3, 20, 20) if args.quick else (args.devices, args.poses, args.test_poses)
    out = R.ensure_dir(args.out)
    print(R.cpu_summary())
    per = {}
    rows, csv_rows = [], []
    for case in args.cases:
        errors = CASES[case]
        srcs = [s for s in args.sources if s != "image"]
        res = {s: [] for s in args.sources}
        for k in R.progress(range(n_dev), f"calibration {case}"):
            for s, v in device_result(errors, k, srcs, n_cal, n_test).items():
                res[s].append(v)
        if "image" in args.sources:
            n_img = min(n_dev, args.image_devices or n_dev)
            partial = out / f"partial_{case}_image.json"
            res["image"] = _load_partial(partial, n_cal, n_test) if args.resume else []
            for k in R.progress(range(len(res["image"]), n_img), f"calibration {case} images"):
                res["image"].append(device_result(errors, k, ("image",), n_cal, n_test)["image"])
                R.write_text(partial, json.dumps({"poses": n_cal, "test_poses": n_test, "devices": res["image"]},
                                                 indent=1))
                print(f"{case} image device {k}: after / before "
                      f"{res['image'][-1]['after_m'] / res['image'][-1]['before_m']:.3f}", flush=True)
            res["image"] = res["image"][:n_img]
        per[case] = res
        for s, lst in res.items():
            if not lst:
                continue
            b = np.array([d["before_m"] for d in lst])
            a = np.array([d["after_m"] for d in lst])
            ratio = a / b
            row = [case, s, len(lst), int(np.median([d["n_cal"] for d in lst])), float(np.median(b)) * 1e3,
                   float(np.median(a)) * 1e3, float(np.median([d["after_p90_m"] for d in lst])) * 1e3,
                   float(np.median(ratio)), float(np.max(ratio)), min(d["rank"] for d in lst),
                   max(d["rank_all"] for d in lst), max(d["cond"] for d in lst), sum(d["ok"] for d in lst)]
            csv_rows.append(row)
            rows.append([row[0], row[1], row[2], row[3], f"{row[4]:.4f}", f"{row[5]:.4f}", f"{row[6]:.4f}",
                         f"{row[7]:.3f}", f"{row[8]:.3f}", row[9], row[10], f"{row[11]:.3g}", f"{row[12]}/{row[2]}"])
    headers = ["case", "lines", "devices", "cal. poses", "before med (mm)", "after med (mm)", "after p90 (mm)",
               "after / before (median)", "max", "rank (10 free)", "rank (all 11)", "max cond", "identified"]
    rt = round_trip(min(n_dev, 5), n_cal)
    text = (f"Encoder + FK handle position error before / after calibrating from the leg camera: {n_dev} "
            f"devices, {n_cal} calibration and {n_test} test poses each (per-device medians, then the median "
            f"over devices).\n\n" + R.markdown_table(headers, rows)
            + f"\n\nRound trip (leg-chain errors, ideal encoders, exact lines, {rt['devices']} devices): largest "
              f"error of an identified parameter {rt['max_param_error']:.2e} ({rt['parameter']}, standard error "
              f"{rt['its_std_error']:.1e}).\n\n{R.cpu_summary()}\n")
    R.write_text(out / "calibration.md", text)
    R.write_csv(out / "calibration.csv", headers, csv_rows)
    R.write_text(out / "summary.json", json.dumps({"per_device": per, "round_trip": rt, "devices": n_dev,
                                                   "poses": n_cal, "test_poses": n_test}, indent=1, default=float))
    from .calibration_plots import plot_before_after
    png = plot_before_after(per, out / "calibration.png")
    print(text)
    print(f"wrote {out / 'calibration.md'}, calibration.csv, {png.name}, summary.json")
    return 0
