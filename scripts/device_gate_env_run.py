"""Do camera pose sources keep their lock on non-nominal devices? Episodes of the zero residual with
``device_errors`` set, counted by how they end and by the source's non-ok reasons per step.

    python scripts/device_gate_env_run.py vision 5 paper            # source, seeds, noise
    python scripts/device_gate_env_run.py vision 5 gaussian:0.3
    python scripts/device_gate_env_run.py vision_image 3 paper      # 0.3 s episodes (rendering is slow)

Used for the gate-model figures in the README (timeouts on `typical` devices before / after the
model term of the integrity gates).
"""

from __future__ import annotations

import argparse
import collections
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from mepam_env.env.mepam_haptic import MEPaMHapticEnv  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("source", help="pose_source, e.g. vision, vision_image")
    ap.add_argument("seeds", type=int, help="number of seeds (0 .. N-1)")
    ap.add_argument("noise", nargs="?", default="paper", help="noise model: none, paper or gaussian:SIGMA_PX")
    ap.add_argument("--device-errors", default="typical", help="preset: none, typical, worn")
    a = ap.parse_args()
    noise = ("gaussian", float(a.noise.split(":", 1)[1])) if a.noise.startswith("gaussian:") else a.noise
    kw = dict(pose_source=a.source, device_errors=a.device_errors, noise=noise)
    if a.source == "vision_image":
        kw["episode_length_s"] = 0.3
    env = MEPaMHapticEnv(**kw)
    ends, reasons = collections.Counter(), collections.Counter()
    for seed in range(a.seeds):
        env.reset(seed=seed)
        while True:
            _, _, te, tr, info = env.step(np.zeros(env.action_space.shape, np.float32))
            if env.source.reason != "ok":
                reasons[env.source.reason] += 1
            if te or tr:
                ends[info.get("termination", "") if te else "truncated"] += 1
                break
    env.close()
    print(f"{a.source} noise={a.noise} device_errors={a.device_errors}: episode ends {dict(ends)}, "
          f"non-ok source steps {dict(reasons)}")


if __name__ == "__main__":
    main()
