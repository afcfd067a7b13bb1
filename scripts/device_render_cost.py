"""What drawing a new device's leg radii and link lengths costs at reset, in CPU time (process_time,
which includes the software renderer's threads).

    python scripts/device_render_cost.py                 # vision_image at 640 x 480, 0.3 s episodes
    python scripts/device_render_cost.py --episodes 3 --episode-s 2.0

Per row: one env (``device_errors`` none or typical, a new device per episode), the median CPU time of
``reset`` and of one zero-action episode after it. A redrawn mesh closes the simulation's renderers
(``sim.device._apply_leg_mesh``), so the first frame of a typical episode makes a new one: its cost is
measured apart (a frame with a new renderer minus a cached one; the episodes' CPU times under load
scatter by more than that), and the extra per new device is the reset difference plus it, as a share
of the nominal episode. Also the in-place edit alone (``apply_device`` with the mesh redraw, no renderer).
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from mepam_env.device.errors import PRESETS  # noqa: E402
from mepam_env.env.mepam_haptic import MEPaMHapticEnv  # noqa: E402
from mepam_env.sim import MEPaMSim  # noqa: E402
from mepam_env.sim.device import apply_device  # noqa: E402


def env_row(source: str, errors: str, episodes: int, episode_s: float, size) -> dict:
    env = MEPaMHapticEnv(pose_source=source, device_errors=errors, episode_length_s=episode_s,
                         extraction_size=size, info_mode="scalars")
    env.reset(seed=100)  # warm-up: renderers, kernels
    resets, eps = [], []
    for k in range(episodes):
        t = time.process_time()
        env.reset(seed=k)
        resets.append(time.process_time() - t)
        t = time.process_time()
        done = False
        while not done:
            _, _, term, trunc, _ = env.step(np.zeros(6))
            done = term or trunc
        eps.append(time.process_time() - t)
    env.close()
    return {"reset_s": float(np.median(resets)), "episode_s": float(np.median(eps))}


def renderer_cost(size, repeats: int = 3) -> tuple[float, float]:
    """(CPU s of a frame with a new renderer, CPU s of a frame with the cached one)."""
    sim = MEPaMSim()
    sim.render_camera(*size)
    new, cached = [], []
    for _ in range(repeats):
        sim.close()
        t = time.process_time()
        sim.render_camera(*size)
        new.append(time.process_time() - t)
        t = time.process_time()
        sim.render_camera(*size)
        cached.append(time.process_time() - t)
    sim.close()
    return float(np.median(new)), float(np.median(cached))


def apply_cost(repeats: int) -> float:
    sim = MEPaMSim()
    ts = []
    for k in range(repeats):
        dev = PRESETS["typical"].sample(np.random.default_rng(k))
        t = time.process_time()
        apply_device(sim, dev)
        sim.reset()
        ts.append(time.process_time() - t)
    sim.close()
    return float(np.median(ts))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--source", default="vision_image")
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--episode-s", type=float, default=0.3)
    ap.add_argument("--size", type=int, nargs=2, default=(640, 480))
    a = ap.parse_args()
    print(f"apply_device(typical) + reset, no renderer: {apply_cost(5) * 1e3:.2f} ms CPU (median of 5)")
    new, cached = renderer_cost(tuple(a.size))
    print(f"frame {a.size[0]} x {a.size[1]} with a new renderer {new * 1e3:.0f} ms CPU, cached {cached * 1e3:.1f} ms")
    rows = {e: env_row(a.source, e, a.episodes, a.episode_s, tuple(a.size)) for e in ("none", "typical")}
    print(f"\n{a.source}, extraction {a.size[0]} x {a.size[1]}, {a.episode_s} s episodes, median of {a.episodes}:\n")
    print("| device_errors | reset (ms CPU) | episode (s CPU) |")
    print("|---|---|---|")
    for e, r in rows.items():
        print(f"| {e} | {r['reset_s'] * 1e3:.1f} | {r['episode_s']:.2f} |")
    n, t = rows["none"], rows["typical"]
    extra = (t["reset_s"] - n["reset_s"]) + (new - cached)
    print(f"\nextra per new device (reset + a new renderer): {extra * 1e3:.0f} ms CPU = "
          f"{100 * extra / n['episode_s']:.1f} % of the nominal episode")


if __name__ == "__main__":
    main()
