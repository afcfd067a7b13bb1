"""Diagnostics of the stacked learned residual (docs/learned_residual.md, section 5).

    python scripts/stacked_diagnostics.py base-scale 0.5 --episodes 3
    python scripts/stacked_diagnostics.py split RUN --episodes 2 [--model best]

``base-scale SCALE``: the base controller of ``configs/ppo_residual_stacked.yaml`` (``StackedResidual``
with a zero policy) at ``residual_force_n = SCALE`` (N) on the held-out profiles (seeds 1000+): force
RMSE felt vs ideal per profile and pooled (N), pooled moment RMSE (mN m), the share of contact steps
(``F_d != 0``) and how often the scale clips the base's force action there.

``split RUN``: the force error of a stacked run and of its base alone (``--compare tdpc+handwritten``'s
controller on the run's env), split into contact and free steps (N), and the policy's own residual
force RMS in contact (N), on ramp / chirp / constant.

``free-fit PROFILE``: how much of the base's free-motion force error (felt - ideal, N, the steps with
F_d = 0) a function of the agent's observation could remove: a ridge regression (lambda 1 on
standardised features) fitted on the free steps of the first ``--episodes - 1`` episodes and applied
to the last one, its correction clipped per axis at each cap (N, the residual's reach in free motion),
first-order (the correction's effect on the motion is ignored). Features: the observation, and the
observation with its one-step difference (an acceleration proxy a memoryless policy does not see).
"""

from __future__ import annotations

import argparse

import numpy as np

from agents.config import load_config
from agents.evaluate import AgentSpec, eval_env_kwargs
from agents.runs import make_single_env
from mepam_env.env import HELD_OUT_PROFILES

EPISODE_S = 2.0
SEED = 1000


def _rms(x) -> float:
    x = np.asarray(x, float)
    return float(np.sqrt(np.mean(x ** 2))) if x.size else 0.0


def _episodes(env, n: int, act):
    """Per step of ``n`` episodes (seeds 1000+): (force error norm, moment error norm, contact, info)."""
    for k in range(n):
        obs, _ = env.reset(seed=SEED + k)
        start, done = True, False
        while not done:
            a = act(obs, start)
            start = False
            obs, _, term, trunc, info = env.step(a)
            done = term or trunc
            yield (float(np.linalg.norm(info["wrench_felt"][:3] - info["wrench_ideal"][:3])),
                   float(np.linalg.norm(info["wrench_felt"][3:] - info["wrench_ideal"][3:])),
                   bool(np.any(info["wrench_desired"][:3] != 0.0)), a, info)


def base_scale(scale_n: float, n: int) -> None:
    cfg = load_config("ppo_residual_stacked")
    allf, allm = [], []
    for p in HELD_OUT_PROFILES:
        kw = eval_env_kwargs(cfg.env_kwargs, p, None, None, EPISODE_S, {"residual_force_n": scale_n})
        env = make_single_env(cfg.env_id, kw, monitor=False, base_controller=cfg.base_controller)
        zero = np.zeros(env.action_space.shape, np.float32)
        rows = list(_episodes(env, n, lambda obs, start: zero))
        env.close()
        fe = np.array([r[0] for r in rows])
        ctc = np.array([r[2] for r in rows])
        base = np.array([r[4]["action_base"][:3] for r in rows])[ctc]
        allf.append(fe)
        allm.append([r[1] for r in rows])
        clipped = float(np.mean(np.any(np.abs(base) >= 1.0, axis=1))) if len(base) else 0.0
        print(f"scale {scale_n} {p}: force RMSE {_rms(fe):.3f} N, contact share {ctc.mean():.2f}, "
              f"contact force RMSE {_rms(fe[ctc]):.3f} N, base force action clipped in contact {clipped:.3f}")
    print(f"scale {scale_n} pooled: force {_rms(np.concatenate(allf)):.3f} N, "
          f"moment {1e3 * _rms(np.concatenate(allm)):.2f} mN m")


def split(run: str, n: int, model: str) -> None:
    spec = AgentSpec(run, which=model)
    base = AgentSpec.compare("tdpc+handwritten", spec)
    scale = float(spec.env_kwargs["residual_force_n"])
    for p in ("ramp", "chirp", "constant"):
        out = {}
        for name, s in (("base", base), ("learned", spec)):
            kw = eval_env_kwargs(s.env_kwargs, p, None, None, EPISODE_S, None)
            env = make_single_env(s.env_id, kw, monitor=False, base_controller=s.base_controller)
            agent = s.agent(env)

            def act(obs, start, agent=agent):
                return agent.predict(obs, episode_start=np.array([start]), deterministic=True)[0]

            rows = list(_episodes(env, n, act))
            env.close()
            fe = np.array([r[0] for r in rows])
            ctc = np.array([r[2] for r in rows])
            pol = np.array([np.asarray(r[3], float).reshape(-1)[:3] * scale for r in rows])[ctc]
            out[name] = (_rms(fe), _rms(fe[ctc]), _rms(fe[~ctc]), _rms(np.linalg.norm(pol, axis=1)), ctc.mean())
        b, le = out["base"], out["learned"]
        print(f"{p}: contact share {b[4]:.3f} | all base {b[0]:.3f} learned {le[0]:.3f} | contact base {b[1]:.3f} "
              f"learned {le[1]:.3f} | free base {b[2]:.3f} learned {le[2]:.3f} | policy residual RMS in contact "
              f"{le[3]:.3f} N")


def free_fit(profile: str, n: int, caps=(0.1, 0.25, 0.5)) -> None:
    cfg = load_config("ppo_residual_stacked")
    kw = eval_env_kwargs(cfg.env_kwargs, profile, None, None, EPISODE_S, None)
    env = make_single_env(cfg.env_id, kw, monitor=False, base_controller=cfg.base_controller)
    zero = np.zeros(env.action_space.shape, np.float32)
    seen = []

    def act(obs, start):
        seen.append((np.asarray(obs, float).copy(), start))
        return zero

    rows = list(_episodes(env, n, act))
    env.close()
    obs = np.array([o for o, _ in seen])
    prev = np.array([o if start else seen[i - 1][0] for i, (o, start) in enumerate(seen)])
    episode = np.cumsum([start for _, start in seen]) - 1
    err = np.array([r[4]["wrench_felt"][:3] - r[4]["wrench_ideal"][:3] for r in rows])
    free = ~np.array([r[2] for r in rows])
    fit, test = free & (episode < n - 1), free & (episode == n - 1)
    print(f"{profile}: free share {free.mean():.3f}, free force RMSE {_rms(np.linalg.norm(err[free], axis=1)):.3f} N "
          f"({n - 1} fit episodes, 1 test episode, {test.sum()} test steps)")
    for name, x in (("obs", obs), ("obs + one-step difference", np.hstack([obs, obs - prev]))):
        mu, sd = x[fit].mean(0), x[fit].std(0) + 1e-9
        a = np.hstack([(x - mu) / sd, np.ones((len(x), 1))])
        w = np.linalg.solve(a[fit].T @ a[fit] + np.eye(a.shape[1]), a[fit].T @ err[fit])
        after = [_rms(np.linalg.norm(err[test] + np.clip(-(a[test] @ w), -c, c), axis=1)) for c in caps]
        print(f"  {name}: test free RMSE {_rms(np.linalg.norm(err[test], axis=1)):.3f} N -> "
              + ", ".join(f"{v:.3f} N (cap {c:g} N)" for c, v in zip(caps, after)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    a = sub.add_parser("base-scale", help="the base controller at a residual_force_n (N)")
    a.add_argument("scale_n", type=float)
    a.add_argument("--episodes", type=int, default=3)
    b = sub.add_parser("split", help="contact / free split of a stacked run vs its base")
    b.add_argument("run")
    b.add_argument("--episodes", type=int, default=2)
    b.add_argument("--model", default="final", help="final or best")
    c = sub.add_parser("free-fit", help="how much of the base's free-motion error the observation predicts")
    c.add_argument("profile", choices=list(HELD_OUT_PROFILES))
    c.add_argument("--episodes", type=int, default=5)
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error(f"--episodes must be >= 1, got {args.episodes}")
    if args.cmd == "base-scale":
        if not args.scale_n > 0.0:
            ap.error(f"scale_n must be > 0 (N), got {args.scale_n}")
        base_scale(args.scale_n, args.episodes)
    elif args.cmd == "free-fit":
        if args.episodes < 2:
            ap.error(f"free-fit needs --episodes >= 2 (fit and test), got {args.episodes}")
        free_fit(args.profile, args.episodes)
    else:
        split(args.run, args.episodes, args.model)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
