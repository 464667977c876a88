"""Throughput benchmark of ``PMETPush-v0`` (the env half of ``pmet bench``): single env and
native vector env with random actions, where the time goes, the bare rapier2d step rate of the
same scene, gym-pusht when installed, and memory per env. Everything is measured in one run
and printed; nothing is asserted."""

from __future__ import annotations

import os
import time
from typing import Any, Dict, Optional, Tuple

import gymnasium as gym
import numpy as np

import pmet
from pmet.envs import PMETPushVectorEnv


def rss_bytes() -> int:
    """Resident memory of this process (Linux /proc)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    return 0


def single_env(scenario: str, steps: int, seed: int) -> Dict[str, Any]:
    """A Python loop over one env with random actions; the time split comes from the Rust
    counters, and Python is the rest of the wall time."""
    env = gym.make("PMETPush-v0", scenario=scenario)
    env.action_space.seed(seed)
    _, info = env.reset(seed=seed)
    core = env.unwrapped
    core.clear_timings()
    robot, prev, trial = 0.0, info["robot_time"], info["trial"]
    idle = 0
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, info = env.step(env.action_space.sample())
        idle += info["push"]["status"] not in ("ok", "stalled")
        if term or trunc:
            robot += info["robot_time"] - prev
            _, info = env.reset()
            if info["trial"] != trial:  # a new trial: its clock restarts (acquisition included)
                robot += info["robot_time"]
        else:
            robot += info["robot_time"] - prev
        prev, trial = info["robot_time"], info["trial"]
    wall = time.perf_counter() - t0
    t = core.timings()
    dt = pmet.load_scenario(scenario)["physics"]["control_dt"]
    rapier_s = core._task.bench_rapier(20000, 0.02)
    env.close()
    return {"steps": steps, "wall": wall, "timings": t, "robot_s": robot, "physics_s": t["ticks"] * dt, "idle": idle,
            "rapier_bare_steps_per_s": 20000 / rapier_s, "dt": dt}


def vector_env(scenario: str, num: int, threads: int, steps: int, seed: int) -> Tuple[float, float]:
    """Steps/s of a vector env with random actions, and the control ticks simulated per step
    (the work: a push that misses or cannot be reached simulates none)."""
    venv = PMETPushVectorEnv(num_envs=num, num_threads=threads, scenario=scenario)
    venv.reset(seed=seed)
    venv.clear_timings()
    rng = np.random.default_rng(seed)
    rounds = max(steps // num, 4)
    t0 = time.perf_counter()
    for _ in range(rounds):
        venv.step(rng.uniform(-1, 1, (num, 2)).astype(np.float32))
    rate = rounds * num / (time.perf_counter() - t0)
    ticks = venv.timings()["ticks"] / (rounds * num)
    venv.close()
    return rate, ticks


def two_independent_envs(scenario: str, steps: int, seed: int) -> float:
    """Throughput of 2 Python threads each stepping its own env (the GIL is released in the
    step) over 1 thread stepping both: the machine's own 2-core scaling on this workload, with
    no batch barrier. The two envs have the same seed and actions, so the two threads have the
    same work (envs with different seeds differ several-fold in it: a random push that cannot
    be reached simulates nothing)."""
    import threading

    def run(envs, out, k):
        n = 0
        for e in envs:
            rng = np.random.default_rng(seed)
            for _ in range(steps // 2):
                _, _, term, trunc, _ = e.step(rng.uniform(-1, 1, 2).astype(np.float32))
                n += 1
                if term or trunc:
                    e.reset()
        out[k] = n

    rates = []
    for threads in (1, 2):
        envs = [gym.make("PMETPush-v0", scenario=scenario) for _ in range(2)]
        for e in envs:
            e.reset(seed=seed)
        out = [0, 0]
        groups = [envs] if threads == 1 else [[envs[0]], [envs[1]]]
        ts = [threading.Thread(target=run, args=(g, out, k)) for k, g in enumerate(groups)]
        t0 = time.perf_counter()
        for t in ts:
            t.start()
        for t in ts:
            t.join()
        rates.append(sum(out) / (time.perf_counter() - t0))
    return rates[1] / rates[0]


def gym_pusht(steps: int, seed: int) -> Optional[Dict[str, float]]:
    """gym-pusht's PushT-v0 with random actions, if installed: steps/s and the simulated
    seconds per wall second (10 Hz control: 0.1 s per step)."""
    try:
        import gym_pusht  # noqa: F401
    except ImportError:
        return None
    env = gym.make("gym_pusht/PushT-v0", obs_type="state")
    env.reset(seed=seed)
    env.action_space.seed(seed)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            env.reset()
    rate = steps / (time.perf_counter() - t0)
    env.close()
    return {"steps_per_s": rate, "sim_s_per_s": rate * 0.1}


def memory(scenario: str, num: int, growth_steps: int, seed: int) -> Dict[str, Any]:
    """RSS per env of a vector env of `num` envs after their first reset, and (if
    `growth_steps`) the RSS every tenth of `growth_steps` random-action steps."""
    r0 = rss_bytes()
    venv = PMETPushVectorEnv(num_envs=num, num_threads=2, scenario=scenario, copy=False)
    venv.reset(seed=seed)
    per_env = (rss_bytes() - r0) / num
    curve = []
    if growth_steps:
        rng = np.random.default_rng(seed)
        done = 0
        every = max(growth_steps // 10, num)
        while done < growth_steps:
            for _ in range(max(every // num, 1)):
                venv.step(rng.uniform(-1, 1, (num, 2)).astype(np.float32))
                done += num
            curve.append((done, rss_bytes()))
    venv.close()
    return {"per_env": per_env, "curve": curve}


def main(scenario: str = "peanut", steps: int = 300, growth_steps: int = 0, seed: int = 0) -> int:
    print(f"PMETPush-v0 throughput, random actions on '{scenario}', {os.cpu_count()} cores "
          f"(one run; every figure below comes from it)")
    m = memory(scenario, 32, 0, seed)  # first, before other runs leave freed memory behind
    s = single_env(scenario, steps, seed)
    t, wall = s["timings"], s["wall"]
    rust = sum(t[k] for k in ("rapier", "friction_and_tick", "push_other", "sensing", "fit", "task"))
    physics = t["rapier"] + t["friction_and_tick"]
    print(f"single env, 1 thread, Python loop: {steps / wall:.1f} steps/s; "
          f"{s['robot_s'] / wall:.2f} robot-seconds per wall second (transit included), "
          f"{s['physics_s'] / wall:.2f} simulated physics seconds per wall second")
    print(f"  {s['idle'] / steps:.0%} of the random pushes were not executed (line-up or end out of reach, line-up "
          f"blocked, or nothing met): most simulate nothing and are not followed by a localization; "
          f"{t['ticks'] / steps:.0f} control ticks per step on average")
    print("  time split of the single-env run:")
    for name, v in [("rapier2d steps", t["rapier"]), ("friction model, servo, rest of the ticks",
                                                      t["friction_and_tick"]),
                    ("push primitive outside the ticks", t["push_other"]), ("sensing (scan, trace)", t["sensing"]),
                    ("LM fits (shape, localization)", t["fit"]), ("task (trials, obs, info)", t["task"]),
                    ("Python, bindings, JSON", wall - rust)]:
        print(f"    {name:42} {v / steps * 1e3:7.2f} ms/step  {v / wall:6.1%}")
    print(f"    {'physics (rapier + friction model + ticks)':42} {physics / steps * 1e3:7.2f} ms/step  "
          f"{physics / wall:6.1%}")
    in_env = t["rapier_steps"] / t["rapier"] if t["rapier"] else float("nan")
    print(f"  rapier2d: {in_env:,.0f} steps/s inside the env; the bare scene (object + fingertip in "
          f"contact, no friction model) {s['rapier_bare_steps_per_s']:,.0f} steps/s, i.e. at most "
          f"{s['rapier_bare_steps_per_s'] * s['dt']:.0f} simulated s per wall s at dt = {s['dt'] * 1e3:g} ms; "
          f"whole ticks run at {t['ticks'] / physics:,.0f} ticks/s")
    for num in (2, 4, 8, 16):
        # the same seeds and actions on 1 and 2 threads: the same work
        (r1, ticks), (r2, _) = (vector_env(scenario, num, threads, max(2 * steps, 50 * num), seed)
                                for threads in (1, 2))
        print(f"vector env, {num} envs: {r1:6.1f} steps/s on 1 thread, {r2:6.1f} on 2 "
              f"({r2 / r1:.2f}×); {ticks:.0f} control ticks per step")
    ceiling = two_independent_envs(scenario, 2 * steps, seed)
    print(f"  the machine's own scaling on this workload (2 threads, each its own env, no batch barrier): "
          f"{ceiling:.2f}×")
    p = gym_pusht(3000, seed)
    if p is None:
        print("gym-pusht: not installed (pip install gym-pusht to compare in the same run)")
    else:
        ours = s["physics_s"] / wall
        print(f"gym-pusht PushT-v0 (state obs): {p['steps_per_s']:.0f} steps/s = {p['sim_s_per_s']:.1f} simulated s "
              f"per wall s; PMETPush-v0 {ours:.2f} ({ours / p['sim_s_per_s']:.2f}×)")
    print(f"memory: {m['per_env'] / 2**20:.2f} MiB RSS per env (32-env vector env after reset)")
    if growth_steps:
        m = memory(scenario, 32, growth_steps, seed)
        first = m["curve"][0][1]
        print("  RSS over " + ", ".join(f"{n // 1000}k: {(r - first) / 2**20:+.1f}" for n, r in m["curve"])
              + " MiB (relative to the first point)")
    return 0
