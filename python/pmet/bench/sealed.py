"""What sealing costs (``pmet bench-sealed``): a push's round trip to the agent's process, and
an evaluation's wall time sealed against in process, measured in one run, interleaved."""

from __future__ import annotations

import statistics
import time
from typing import Any, Dict, List

import gymnasium as gym
import numpy as np

from pmet._core import DEFAULT_MAX_PUSHES
from pmet.agents import RandomAgent
from pmet.envs.push import split_truth
from pmet.evaluation.runner import Sealing, agent_context, evaluate
from pmet.evaluation.sealed import AgentHost


def round_trip(calls: int = 2000, seed: int = 0) -> Dict[str, float]:
    """Mean time of one push's exchange with the agent's process (the ``random`` agent, an
    ``observe`` and an ``act`` with a real step's observation and info), against the same
    calls in process, µs."""
    env = gym.make("PMETPush-v0")
    obs, info = env.reset(seed=seed)
    obs, reward, terminated, _, info = env.step(np.zeros(2, np.float32))
    public, _ = split_truth(info)
    ctx = agent_context(env, seed, DEFAULT_MAX_PUSHES)
    local = RandomAgent.for_context(ctx)
    t0 = time.perf_counter()
    for _ in range(calls):
        local.observe(obs, reward, terminated, public)
        local.act(obs, public)
    t_local = (time.perf_counter() - t0) / calls
    with AgentHost("random") as host:
        pol = host.trial(ctx)
        pol.reset_trial(public)
        for _ in range(100):  # warm-up
            pol.observe(obs, reward, terminated, public)
            pol.act(obs, public)
        t0 = time.perf_counter()
        for _ in range(calls):
            pol.observe(obs, reward, terminated, public)
            pol.act(obs, public)
        t_sealed = (time.perf_counter() - t0) / calls
        pol.end()
        pol.close()
        t0 = time.perf_counter()
        for _ in range(20):
            p = host.trial(ctx)
            p.end()
            p.close()
        t_trial = (time.perf_counter() - t0) / 20
    t0 = time.perf_counter()
    with AgentHost("manipulation_map"):
        t_start = time.perf_counter() - t0
    env.close()
    return {
        "in_process_us": t_local * 1e6,
        "sealed_us": t_sealed * 1e6,
        "round_trip_us": (t_sealed - t_local) * 1e6,
        "trial_fork_ms": t_trial * 1e3,
        "host_start_ms": t_start * 1e3,
    }


def evaluation(agent: str, scenario: str, trials: int, iterations: int, repeats: int) -> Dict[str, Any]:
    """Wall times of ``agent``'s evaluation in process and sealed, ``repeats`` of each,
    alternating; their medians and the ratio."""
    times: Dict[str, List[float]] = {"in-process": [], "auto": []}
    for _ in range(repeats):
        for mode in times:
            t0 = time.perf_counter()
            evaluate(agent, scenario, trials, iterations, 0, progress=False, sealing=Sealing(mode))
            times[mode].append(time.perf_counter() - t0)
    med = {k: statistics.median(v) for k, v in times.items()}
    return {
        "in_process_s": med["in-process"],
        "sealed_s": med["auto"],
        "ratio": med["auto"] / med["in-process"],
        "runs": times,
    }


def main(calls: int, agent: str, scenario: str, trials: int, iterations: int, repeats: int) -> int:
    rt = round_trip(calls)
    print(
        f"one push's exchange with the agent's process: {rt['sealed_us']:.0f} µs sealed, "
        f"{rt['in_process_us']:.0f} µs in process: the round trip costs {rt['round_trip_us']:.0f} µs"
    )
    print(
        f"a trial's fresh child (fork, context, end, exit): {rt['trial_fork_ms']:.1f} ms; "
        f"starting the agent's process and loading the map: {rt['host_start_ms']:.0f} ms"
    )
    ev = evaluation(agent, scenario, trials, iterations, repeats)
    print(
        f"{agent} on {scenario}, {trials} x {iterations}, seed 0 (median of {repeats}, interleaved): "
        f"{ev['in_process_s']:.2f} s in process, {ev['sealed_s']:.2f} s sealed: {ev['ratio']:.3f}x"
    )
    return 0
