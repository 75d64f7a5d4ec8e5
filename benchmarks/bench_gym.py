"""Speed of the Gymnasium environments (issue: >= 500,000 vector steps/s at N = 1024 on the paper's
discrete plant, >= 100,000 on the continuous plant with 10 RK4 sub-steps, a single env step <= 20 us).

    python benchmarks/bench_gym.py [--n 1024] [--steps 2000]

Each figure is the best of three timed turns after a warm-up (compilation excluded); the
action is the zero residual (the classical controller flies) unless said otherwise.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import auvtrack.gym as ag
from auvtrack.io.scenario import find_scenario

#: noise and a varying current (the paper's law on its Euler plant loses a model 2 % off within 120 s)
REALISM = {"seed": 1, "noise": {"eta_std": [0.002, 0.002, 0.002, 0.0002, 0.0002, 0.0002], "nu_std": 0.001},
           "current": {"mean": [0.1, 0.05, 0.0], "std": 0.01, "time_constant": 60.0}}


def vector_rate(env, steps: int, turns: int = 3) -> float:
    env.reset(seed=0)
    actions = np.zeros(env.action_space.shape, dtype=np.float32)
    for _ in range(20):
        env.step(actions)
    best = float("inf")
    for _ in range(turns):
        start = time.perf_counter()
        for _ in range(steps):
            env.step(actions)
        best = min(best, time.perf_counter() - start)
    return env.num_envs * steps / best


def single_step_us(env, steps: int, turns: int = 3) -> float:
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    best = float("inf")
    for _ in range(turns):
        env.reset(seed=0)
        start = time.perf_counter()
        for _ in range(steps):
            env.step(action)
        best = min(best, time.perf_counter() - start)
    return best / steps * 1e6


def station_keeping(n: int) -> None:
    """StationKeeping-v0 (a BlueROV2 Heavy on eight thrusters, its realism redrawn per episode): the reset of one
    env and of a vector env of n vehicles (targets: the reset of 4096 within 1 s), and its memory per vehicle."""
    import tracemalloc

    import gymnasium

    env = gymnasium.make("auvtrack/StationKeeping-v0")
    env.reset(seed=0)
    start = time.perf_counter()
    for seed in range(50):
        env.reset(seed=seed)
    single = (time.perf_counter() - start) / 50
    tracemalloc.start()
    venv = ag.make_vector("auvtrack/StationKeeping-v0", n)
    venv.reset(seed=0)
    held = tracemalloc.get_traced_memory()[0]
    tracemalloc.stop()
    start = time.perf_counter()
    venv.reset(seed=1)
    wall = time.perf_counter() - start
    print(f"StationKeeping-v0: reset of one env {single * 1e3:.2f} ms; of {n} vehicles {wall:.2f} s (target <= 1 s: "
          f"{'met' if wall <= 1.0 else 'NOT met'}); memory {held / n / 1e3:.0f} kB a vehicle ({held / 1e9:.2f} GB "
          f"for {n}, an episode of {venv._ep.N} steps)")


def missions(n: int) -> None:
    """The -v1 ids (a mission drawn per episode from a bank of planned shapes): the reset of one env with its bank
    planned and before, the first and a later reset of a vector env of n vehicles, the memory a vehicle."""
    import tracemalloc

    import gymnasium

    for env_id in ("auvtrack/Tracking-v1", "auvtrack/StationKeeping-v1"):
        env = gymnasium.make(env_id)
        start = time.perf_counter()
        for seed in range(50):
            env.reset(seed=seed)
        cold = (time.perf_counter() - start) / 50
        bank = env.unwrapped._ep.missions
        for j in range(bank.dist.bank):
            bank[j]
        start = time.perf_counter()
        for seed in range(50, 100):
            env.reset(seed=seed)
        warm = (time.perf_counter() - start) / 50
        venv = ag.make_vector(env_id, n)
        start = time.perf_counter()
        venv.reset(seed=0)
        first = time.perf_counter() - start
        start = time.perf_counter()
        venv.reset(seed=1)
        again = time.perf_counter() - start
        rate = vector_rate(venv, 200, turns=1)
        del venv
        tracemalloc.start()                      # (it slows Python: the memory of another env, untimed)
        measured = ag.make_vector(env_id, n)
        measured.reset(seed=0)
        held = tracemalloc.get_traced_memory()[0]
        tracemalloc.stop()
        steps = measured._ep.N
        del measured
        print(f"{env_id}: reset of one env {warm * 1e3:.2f} ms ({cold * 1e3:.1f} ms while its bank of {bank.dist.bank} "
              f"missions is planned); of {n} vehicles {first:.2f} s the first time, {again:.2f} s later; memory "
              f"{held / n / 1e3:.0f} kB a vehicle ({held / 1e9:.2f} GB, episodes of {steps} steps); "
              f"{rate:,.0f} env steps/s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1024, help="vehicles of the vector env")
    ap.add_argument("--steps", type=int, default=1000, help="vector steps per timed turn")
    args = ap.parse_args()
    paper = find_scenario("paper_perturbed_geso")
    continuous = paper.replace({"plant.kind": "rk4", "plant.substeps": 10})
    cases = [("paper mission, Euler plant, residual (PD + GESO)", paper, {}, 500_000),
             ("paper mission, Euler plant, tau", paper, {"action": "tau"}, 500_000),
             ("paper mission, RK4 plant, 10 sub-steps, tau", continuous, {"action": "tau"}, 100_000),
             ("paper mission, RK4 plant, 10 sub-steps, residual", continuous, {}, None),
             ("paper mission, noise and current redrawn per episode", paper.replace({"realism": REALISM}), {},
              None)]
    print(f"vector env, N = {args.n}, {args.steps} steps per turn:")
    for label, scenario, options, target in cases:
        env = ag.AuvtrackVectorEnv(args.n, scenario, **options)
        rate = vector_rate(env, args.steps)
        verdict = "" if target is None else f"  (target >= {target:,}: {'met' if rate >= target else 'NOT met'})"
        print(f"  {label:52s} {rate:12,.0f} env steps/s{verdict}")
    env = ag.AuvtrackVectorEnv(args.n, paper.replace({"realism": REALISM}))
    start = time.perf_counter()
    env.reset(seed=1)
    wall = time.perf_counter() - start
    steps = env._ep.N
    print(f"  reset of {args.n} vehicles with their realism redrawn: {wall:.2f} s, {wall / args.n * 1e3:.2f} ms a vehicle "
          f"(an episode of {steps} steps at the rate above: {steps / 5e5 * 1e3:.1f} ms)")
    station_keeping(4096)
    missions(4096)
    print("single env (AuvtrackEnv.step from Python):")
    for label, scenario in (("paper mission, Euler plant, residual", paper),
                            ("paper mission, RK4 plant, residual", continuous)):
        us = single_step_us(ag.AuvtrackEnv(scenario), 5000)
        print(f"  {label:52s} {us:8.2f} us/step  (target <= 20: {'met' if us <= 20 else 'NOT met'})")
    import gymnasium

    wrapped = gymnasium.make("auvtrack/Tracking-v1")
    us = single_step_us(wrapped, 3000)
    print(f"  {'gymnasium.make(auvtrack/Tracking-v1), with its wrappers':52s} {us:8.2f} us/step")


if __name__ == "__main__":
    main()
