"""A/B of the tracking gate: an older mepam_env's (copied as package mepam_env_before into $AB_BEFORE_DIR,
default /tmp/ab; set-up as in scripts/ab_speed.py, e.g. <before> = 8cb9581, the Python gate) against this
one's, on the same fuzzed tracks: decisions, reasons, innovation and bound differences, and the CPU time
per check (thread time).

Run:    python scripts/gate_ab.py [tracks=300] [frames=200]
"""
import os, sys, time

sys.path.insert(0, os.environ.get("AB_BEFORE_DIR", "/tmp/ab"))
import numpy as np

from mepam_env.control import tracking_gate as new
from mepam_env.kinematics import home_pose
from mepam_env_before.control import tracking_gate as old

tracks = int(sys.argv[1]) if len(sys.argv) > 1 else 300
frames = int(sys.argv[2]) if len(sys.argv) > 2 else 200
B = home_pose().vertices()
rng = np.random.default_rng(0)
keys = ("noise_m", "max_speed_m_s", "max_accel_m_s2", "history", "reacquire_frames", "encoder_bias_m", "enabled")
n = decided = reasons = 0
d_innov = d_bound = 0.0
for _ in range(tracks):
    p = new.TrackingGateParams(noise_m=float(rng.choice([1e-4, 3e-4, 2.1e-3])), history=int(rng.integers(1, 8)),
                               reacquire_frames=int(rng.integers(2, 6)))
    g1, g0 = new.TrackingGate(p), old.TrackingGate(old.TrackingGateParams(**{k: getattr(p, k) for k in keys}))
    g1.reset(0.0, B)
    g0.reset(0.0, B)
    t, x = 0.0, B.copy()
    for _ in range(frames):
        t += 0.004 * float(rng.choice([1, 1, 1, 2, 0.5]))  # 250 Hz with dropped and doubled frames
        x = x + rng.normal(0, 3e-4, 3)
        v = x + rng.normal(0, p.noise_m / 3, (3, 3))
        if rng.random() < 0.05:
            v = v + rng.normal(0, 0.02, 3)  # a jump
        if rng.random() < 0.01:
            v = v * np.nan  # a non-finite estimate
        a, b = g1.check(t, v), g0.check(t, v)
        n += 1
        decided += a != b
        reasons += g1.reason != g0.reason
        for attr in ("innovation_m", "bound_m"):
            u, w = getattr(g1, attr), getattr(g0, attr)
            if np.isfinite(u) and np.isfinite(w):
                if attr == "innovation_m":
                    d_innov = max(d_innov, abs(u - w))
                else:
                    d_bound = max(d_bound, abs(u - w))
print(f"{n} checks: decisions differ {decided}, reasons differ {reasons}, max |innovation diff| {d_innov:.2g} m, "
      f"max |bound diff| {d_bound:.2g} m")
for name, mod in (("before", old), ("after", new)):
    g = mod.TrackingGate(mod.TrackingGateParams())
    g.reset(0.0, B)
    vs = [B + 1e-5 * k for k in range(5000)]
    t0 = time.thread_time()
    for k in range(5000):
        g.check(0.004 * (k + 1), vs[k])
    print(f"{name}: {(time.thread_time() - t0) / 5000 * 1e6:.1f} us per check (5,000 accepted frames)")
