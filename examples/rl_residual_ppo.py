"""Train a residual policy on top of PD + GESO with Stable-Baselines3's PPO, and draw its learning curve.

    python -m pip install 'auvtrack[rl]'
    python examples/rl_residual_ppo.py --minutes 5 --out docs/images/rl_learning_curve.png

The task is auvtrack/StationKeeping-v0 (a BlueROV2 Heavy on its eight thrusters, continuous
plant, a 0.3 m/s current and a sinusoidal disturbance), cut to its first 60 s so that an
episode is 1200 steps.  The policy adds a residual of at most ``--scale`` of the thrusters'
capacity to the classical controller's tau; the classical controller flies alone with a zero
residual.  Every ``--eval-every`` steps of training the policy (deterministic) and PD + GESO
fly the same evaluation episodes (seeds 1000, 1001, ...): the curve shows both returns.
Prints one line per evaluation; writes the figure and a CSV of the curve beside it.
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np

import auvtrack.gym as ag
from auvtrack.gym.baselines import record_episode
from auvtrack.io.scenario import Scenario, find_scenario


def task(seconds: float) -> Scenario:
    """The station-keeping scenario's first ``seconds`` of mission."""
    data = find_scenario(ag.IDS["auvtrack/StationKeeping-v0"]["scenario"]).to_dict()
    data["mission"].pop("tail", None)
    data["mission"].update(until_rest=False, duration=seconds)
    return Scenario.from_dict(data, source="station keeping, first 60 s")


def evaluate(env, policy, seeds) -> float:
    """The mean return of ``policy`` (None: the zero residual, PD + GESO alone) over the episodes of ``seeds``."""
    return float(np.mean([record_episode(env, policy, seed)[0] for seed in seeds]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=5.0, help="training time (default 5)")
    ap.add_argument("--envs", type=int, default=8, help="parallel episodes of the training (default 8)")
    ap.add_argument("--scale", type=float, default=0.05, help="the residual's full scale, a fraction of tau_scale")
    ap.add_argument("--log-std", type=float, default=-2.0,
                    help="the policy's initial log standard deviation (default -2: exploration of 14 %% of the scale)")
    ap.add_argument("--eval-every", type=int, default=20_000, help="training steps between evaluations")
    ap.add_argument("--eval-episodes", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("rl_learning_curve.png"))
    args = ap.parse_args()

    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    scenario = task(60.0)
    options = {"action": "residual", "residual_scale": args.scale, "observe_disturbance": True}
    train = VecNormalize(make_vec_env(lambda: ag.AuvtrackEnv(scenario, **options), n_envs=args.envs, seed=args.seed),
                         norm_reward=True)
    model = PPO("MlpPolicy", train, n_steps=1024, batch_size=1024, learning_rate=3e-4, gamma=0.99, ent_coef=0.0,
                policy_kwargs={"net_arch": [64, 64], "log_std_init": args.log_std}, seed=args.seed, verbose=0)
    evaluation = ag.AuvtrackEnv(scenario, **options)
    seeds = list(range(1000, 1000 + args.eval_episodes))
    baseline = evaluate(evaluation, None, seeds)

    def policy(obs):
        action, _ = model.predict(train.normalize_obs(obs), deterministic=True)
        return action

    rows = [(0, evaluate(evaluation, policy, seeds), baseline, 0.0)]
    print(f"PD + GESO alone: mean return {baseline:.4f} over seeds {seeds}")
    print(f"{0:9d} steps  policy {rows[0][1]:.4f}")
    start = time.perf_counter()
    steps = 0
    while time.perf_counter() - start < args.minutes * 60:
        model.learn(args.eval_every, reset_num_timesteps=False)
        steps += args.eval_every
        train.training = False
        ret = evaluate(evaluation, policy, seeds)
        train.training = True
        rows.append((steps, ret, baseline, time.perf_counter() - start))
        print(f"{steps:9d} steps  policy {ret:.4f}  ({rows[-1][3]:.0f} s)")

    args.out.parent.mkdir(parents=True, exist_ok=True)
    with open(args.out.with_suffix(".csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["training_steps", "policy_return", "pd_geso_return", "wall_seconds"])
        w.writerows(rows)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    x = [r[0] for r in rows]
    ax.plot(x, [r[1] for r in rows], "o-", label="PPO residual on PD + GESO")
    ax.axhline(baseline, color="k", ls="--", label="PD + GESO alone")
    ax.set_xlabel("training steps")
    ax.set_ylabel(f"mean return, {len(seeds)} evaluation episodes")
    ax.set_title("StationKeeping-v0, first 60 s: residual PPO")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out} and {args.out.with_suffix('.csv')}")


if __name__ == "__main__":
    main()
