"""The classical controllers through the same environment: what a learned policy is compared with.

    from auvtrack.gym.baselines import run_baselines, record_episode
    rows = run_baselines("paper_perturbed_geso", seeds=range(5))        # every tracking law
    ret, result = record_episode(env, policy, seed=3)                    # any policy, as a SimulationResult

:func:`run_baselines` flies each registered tracking law (PD + GESO, the paper's, first)
through :class:`~auvtrack.gym.env.AuvtrackEnv` in residual mode with a zero residual, on the
episodes of the given seeds: the same draws of the realism options a policy meets with those
seeds.  Each row holds the episode's return and the benchmark's metrics of its trajectory
(:func:`auvtrack.studies.benchmark.run_metrics`), so a policy's :func:`record_episode` is
scored by the same numbers.
"""

from __future__ import annotations

import time

import numpy as np

from auvtrack.gym.env import AuvtrackEnv
from auvtrack.sim.engine import STATUS_TEXT, SimulationResult

__all__ = ["record_episode", "run_baselines", "tracking_laws"]


def tracking_laws() -> list[str]:
    """The registered laws that track a reference (every law but the path-following ones), the paper's first."""
    from auvtrack.control.laws import LAWS

    names = list(LAWS.names())
    return sorted(names, key=lambda n: (n not in ("paper", "sampled"), names.index(n)))


def record_episode(env: AuvtrackEnv, policy=None, seed=None) -> tuple[float, SimulationResult]:
    """Fly one episode of ``env`` with ``policy(observation) -> action`` (None: the zero action).

    Returns
    -------
    (float, SimulationResult)
        The episode's return, and its trajectory as a simulation result (the mission's
        samples, as :func:`~auvtrack.sim.engine.simulate` gives them, with the commanded
        pulse widths of a vehicle with thrusters; the metrics take it as they take a run of
        the simulator).  A start hold's figures are not in it: the episode is the mission.
    """
    env = getattr(env, "unwrapped", env)
    obs, info = env.reset(seed=seed)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    first = env.state()
    eta, nu, tau, dhat, pwm = [first["eta"]], [first["nu"]], [], [], []
    thrusters = bool(env._ep.vehicle.thrusters)
    total, start = 0.0, time.perf_counter()
    while True:
        action = zero if policy is None else policy(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        total += reward
        s = env.state()
        eta.append(s["eta"])
        nu.append(s["nu"])
        tau.append(s["tau"])
        dhat.append(s["d_hat"])
        if thrusters:
            pwm.append(env.pulse_widths())
        if terminated or truncated:
            break
    ep = env._ep
    steps = len(tau)
    n0 = ep.n_hold
    rows = slice(n0, n0 + steps + 1)
    ref_eta, ref_dot, ref_ddot = ep.reference_rows(0)
    diverged = bool(terminated) and info["status"] in list(STATUS_TEXT.values())[1:]
    result = SimulationResult(
        t=np.arange(steps + 1) * ep.T + float(ep.reference.t[0]), eta=np.array(eta), nu=np.array(nu),
        eta_d=ref_eta[rows].copy(), eta_d_dot=ref_dot[rows].copy(), eta_d_ddot=ref_ddot[rows].copy(),
        tau=np.array(tau).reshape(steps, 6), d=np.asarray(ep.base.d[n0:n0 + steps]).copy(),
        d_hat=np.array(dhat).reshape(steps, 6), T=ep.T, plant=ep.kwargs.get("plant", "euler"),
        K_P=np.full(6, np.nan), K_D=np.full(6, np.nan), observer=None, steps=steps, diverged=diverged,
        message=info["status"], wall_seconds=time.perf_counter() - start,
        pwm=np.array(pwm).reshape(steps, -1) if thrusters else np.zeros((0, 0)),
        thruster_names=[th.name for th in ep.vehicle.thrusters],
        settings={"law": ep.kwargs.get("law"), "action": env.config.action, "realism_seed": info["realism_seed"]})
    return total, result


def run_baselines(scenario="paper_perturbed_geso", laws=None, seeds=(0,), **options) -> list[dict]:
    """Each law flies the episodes of ``seeds`` through the environment: one row per law and seed.

    Parameters
    ----------
    scenario
        As :class:`~auvtrack.gym.env.AuvtrackEnv`.
    laws : list of str, optional
        Registered tracking laws (default: :func:`tracking_laws`).
    seeds
        The episodes' seeds (``reset(seed=...)``).
    **options
        The environment's options (``reward``, ``randomize``, ``lost_position_m``, ...);
        ``action`` is "residual", the residual zero.

    Returns
    -------
    list of dict
        ``law``, ``seed``, ``return``, ``steps``, ``status``, ``realism_seed`` and the
        metrics of :func:`~auvtrack.studies.benchmark.run_metrics` (a failed episode is a row
        like the others: its ``failed`` flag says so).
    """
    from auvtrack.studies.benchmark import run_metrics

    rows = []
    for law in (tracking_laws() if laws is None else laws):
        env = AuvtrackEnv(scenario, **{**options, "action": "residual", "law": law})
        for seed in seeds:
            total, result = record_episode(env, None, seed)
            metrics = run_metrics(result, env.config.lost_position_m, vehicle=env._ep.vehicle)
            rows.append({"law": law, "seed": seed, "return": total, "steps": result.steps,
                         "status": result.message, "realism_seed": result.settings["realism_seed"], **metrics})
    return rows
