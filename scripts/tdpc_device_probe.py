"""``tdpc``'s observer against the energy at the user port on the typical device (docs/zwidth.md, sessions 14-15).

    python scripts/tdpc_device_probe.py "vision paper" 2742 [--off belt_compliance backlash ...]

One Z-width protocol point (``agents.benchmark.zwidth_protocol``: default hand, B = 2 N s/m, the
tap and ramp-push episodes, seed 0) with ``passivity_control="tdpc"`` on the typical device of seed
0, with the error classes named by ``--off`` switched off (``mepam_env.device.errors.ERROR_CLASSES``;
``--device none`` for the nominal device). Per episode: the energy created at the user port (mJ,
``max(0, -min E_user)``), the passivity observer's energy at the motors (``info["passivity_energy_j"]``:
its minimum and end, mJ) and the largest variable damping the controller added (N s/m). A passivity
observer that stays >= 0 while the user port creates energy is blind to what lies between the two ports
(session 14: the belt twist read one step early, fixed in ``mepam_env.device.encoders`` in session 15).
"""

from __future__ import annotations

import argparse
from dataclasses import replace

from agents.benchmark.zwidth_protocol import HANDS, SOURCES, Rig
from mepam_env.device.errors import ERROR_CLASSES, TYPICAL, DeviceErrors

B_NS_PER_M = 2.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("source", choices=list(SOURCES))
    ap.add_argument("k_n_per_m", type=float, help="wall stiffness K (N/m), > 0")
    ap.add_argument("--device", choices=("typical", "none"), default="typical")
    ap.add_argument("--off", nargs="*", default=[], choices=list(ERROR_CLASSES), help="error classes switched off")
    args = ap.parse_args(argv)
    if not args.k_n_per_m > 0.0:
        ap.error(f"k_n_per_m must be > 0 (N/m), got {args.k_n_per_m}")
    if args.device == "none" and args.off:
        ap.error("--off applies to the typical device only")
    off = {f: getattr(DeviceErrors(), f) for c in args.off for f in ERROR_CLASSES[c]}
    device = replace(TYPICAL, **off) if args.device == "typical" else "none"
    rig = Rig(SOURCES[args.source], "tdpc", HANDS["default"], device_errors=device)
    label = f"{args.source}, {args.device}" + (f" without {', '.join(args.off)}" if args.off else "")
    for name in rig.protocol.episode_names:
        ep = rig.episode(args.k_n_per_m, B_NS_PER_M, name, record=("passivity_energy_j", "passivity_damping"))
        user, observer = ep["energy_j"], ep["passivity_energy_j"]
        print(f"{label}, K = {args.k_n_per_m:g} N/m, {name}: created at the user port "
              f"{1e3 * max(0.0, -user.min()):.3f} mJ; observer min {1e3 * observer.min():.3f} mJ, end "
              f"{1e3 * observer[-1]:.3f} mJ; largest added damping {ep['passivity_damping'].max():.1f} N s/m")
    rig.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
