"""Throughput benchmark of ``PMETPush-v0`` (the env half of ``pmet bench``): single env and
native vector env with random actions, where the time goes, the bare rapier2d step rate of the
same scene, gym-pusht when installed, and memory per env. Everything is measured in one run
and printed; nothing is asserted."""

from __future__ import annotations

import os
import time
from typing import Any, Dict, Iterator, Tuple

import gymnasium as gym
import numpy as np

from pmet.envs import PMETPushVectorEnv
from pmet.sim import NOT_EXECUTED, load_scenario


def rss_bytes() -> int:
    """Resident memory of this process (Linux /proc)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    return 0


CHUNKS = 10
"""Each comparison runs its sides in turn, a tenth of the work at a time, so that the shared
machine's load, which moves rates by up to 2x within minutes, falls on both sides alike."""


def chunk_ends(k: int, n: int) -> bool:
    """Whether step k (0-based) of n ends one of the min(n, CHUNKS) chunks, the last at k = n - 1."""
    return (k + 1) * CHUNKS // n != k * CHUNKS // n


def alternate(jobs: Dict[str, Iterator[bool]]) -> Dict[str, float]:
    """Advance each generator in turn, one chunk at a time, until all are done; returns the wall
    time each spent. The order reverses every round (A B, B A, A B, ...), so that neither side
    always runs first in a round. A generator yields once when set up, then True after
    each chunk of its work and False when the work is done; its set-up and what follows the
    False (collecting figures, closing) are not timed."""
    for g in jobs.values():
        next(g)
    walls = dict.fromkeys(jobs, 0.0)
    order = list(jobs)
    while order:
        for name in list(order):
            t0 = time.perf_counter()
            more = next(jobs[name])
            walls[name] += time.perf_counter() - t0
            if not more:
                next(jobs[name], None)
                order.remove(name)
        order.reverse()
    return walls


def random_actions(space: gym.spaces.Box, steps: int, seed: int) -> np.ndarray:
    """``steps`` uniform random actions in a Box space, drawn beforehand with numpy: both envs'
    loops then time the env and the Python loop, not gymnasium's ``Box.sample`` (about 37 us a
    call here, 4 % of a PMETPush-v0 step and more of gym-pusht's)."""
    rng = np.random.default_rng(seed)
    return rng.uniform(space.low, space.high, (steps, *space.shape)).astype(space.dtype)


def single_env(scenario: str, steps: int, seed: int, out: Dict[str, Any], bare_rapier: bool = True) -> Iterator[bool]:
    """A Python loop over one env with random actions, in chunks; the time split comes from the
    Rust counters, and Python is the rest of the wall time. Fills ``out`` when done (and, with
    ``bare_rapier``, times the bare rapier scene afterwards, untimed by the caller)."""
    env = gym.make("PMETPush-v0", scenario=scenario)
    actions = random_actions(env.action_space, steps, seed)
    _, info = env.reset(seed=seed)
    core = env.unwrapped
    core.clear_timings()
    robot, prev, trial = 0.0, info["robot_time"], info["trial"]
    idle = 0
    yield
    for k in range(steps):
        _, _, term, trunc, info = env.step(actions[k])
        idle += info["push"]["status"] in NOT_EXECUTED
        if term or trunc:
            robot += info["robot_time"] - prev
            _, info = env.reset()
            if info["trial"] != trial:  # a new trial: its clock restarts (acquisition included)
                robot += info["robot_time"]
        else:
            robot += info["robot_time"] - prev
        prev, trial = info["robot_time"], info["trial"]
        if chunk_ends(k, steps):
            yield True
    yield False
    t = core.timings()
    dt = load_scenario(scenario)["physics"]["control_dt"]
    out.update({"timings": t, "robot_s": robot, "physics_s": t["ticks"] * dt, "idle": idle, "dt": dt})
    if bare_rapier:
        rapier_s, loaded = core._task.bench_rapier(20000, 0.02)
        out.update({"rapier_bare_steps_per_s": 20000 / rapier_s, "rapier_bare_loaded": loaded})
    env.close()


def vector_env(scenario: str, num: int, steps: int, seed: int) -> Tuple[float, float, float]:
    """Steps/s of a vector env with random actions on 1 and on 2 threads (the same seeds and
    actions, run in alternating chunks), and the control ticks simulated per step (the work: a
    push that misses or cannot be reached simulates none)."""
    rounds = max(steps // num, 4)
    ticks = [0.0]

    def run(threads: int) -> Iterator[bool]:
        venv = PMETPushVectorEnv(num_envs=num, num_threads=threads, scenario=scenario)
        venv.reset(seed=seed)
        venv.clear_timings()
        rng = np.random.default_rng(seed)
        yield
        for k in range(rounds):
            venv.step(rng.uniform(-1, 1, (num, 2)).astype(np.float32))
            if chunk_ends(k, rounds):
                yield True
        yield False
        ticks[0] = venv.timings()["ticks"] / (rounds * num)
        venv.close()

    w = alternate({"1": run(1), "2": run(2)})
    return rounds * num / w["1"], rounds * num / w["2"], ticks[0]


def two_independent_envs(scenario: str, steps: int, seed: int) -> float:
    """Throughput of 2 Python threads each stepping its own env (the GIL is released in the
    step) over 1 thread stepping two such envs in turn: the machine's own 2-core scaling on this
    workload, with no batch barrier. All four envs have the same seed and actions, so every
    thread has the same work (envs with different seeds differ several-fold in it: a random
    push that cannot be reached simulates nothing); the two sides run in alternating chunks."""
    import threading

    per_chunk = max(steps // 2 // CHUNKS, 1)

    def make():
        e = gym.make("PMETPush-v0", scenario=scenario)
        e.reset(seed=seed)
        return [e, np.random.default_rng(seed)]

    def advance(state):
        e, rng = state
        for _ in range(per_chunk):
            _, _, term, trunc, _ = e.step(rng.uniform(-1, 1, 2).astype(np.float32))
            if term or trunc:
                e.reset()

    def side(threads: int) -> Iterator[bool]:
        envs = [make(), make()]
        yield
        for _ in range(CHUNKS):
            if threads == 1:
                for st in envs:
                    advance(st)
            else:
                ts = [threading.Thread(target=advance, args=(st,)) for st in envs]
                for t in ts:
                    t.start()
                for t in ts:
                    t.join()
            yield True
        yield False

    w = alternate({"1": side(1), "2": side(2)})
    return w["1"] / w["2"]


def pusht_chunks(steps: int, seed: int) -> Iterator[bool]:
    """gym-pusht's PushT-v0 with random actions, in chunks (run only if installed; 10 Hz
    control: 0.1 simulated s per step)."""
    import gym_pusht  # noqa: F401  (registers PushT-v0)

    env = gym.make("gym_pusht/PushT-v0", obs_type="state")
    env.reset(seed=seed)
    actions = random_actions(env.action_space, steps, seed)
    yield
    for k in range(steps):
        _, _, term, trunc, _ = env.step(actions[k])
        if term or trunc:
            env.reset()
        if chunk_ends(k, steps):
            yield True
    yield False
    env.close()


def versus_pusht(
    scenario: str, steps: int, seed: int, pusht: bool = True, bare_rapier: bool = True
) -> Tuple[Dict[str, Any], float, float]:
    """The single env (``steps`` steps) and, with ``pusht``, gym-pusht (three times as many)
    in alternating chunks, random actions drawn from ``seed``: the single env's figures (see
    :func:`single_env`, plus its ``wall``), gym-pusht's steps/s, and the single env's
    simulated physics seconds per wall second over gym-pusht's (both NaN without it)."""
    s: Dict[str, Any] = {}
    jobs = {"pmet": single_env(scenario, steps, seed, s, bare_rapier)}
    if pusht:
        jobs["pusht"] = pusht_chunks(3 * steps, seed)
    walls = alternate(jobs)
    s["wall"] = walls["pmet"]
    if not pusht:
        return s, float("nan"), float("nan")
    rate = 3 * steps / walls["pusht"]
    return s, rate, (s["physics_s"] / s["wall"]) / (rate * 0.1)


def pusht_ratio(scenario: str, steps: int, seed: int) -> float:
    """Simulated physics seconds per wall second of the single env over gym-pusht's, the two
    run in alternating chunks with random actions drawn from `seed`."""
    return versus_pusht(scenario, steps, seed, bare_rapier=False)[2]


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


def _print_single_env(s: Dict[str, Any], steps: int) -> None:
    """The single env's rates and its time split, from :func:`versus_pusht`'s run ``s``."""
    t, wall = s["timings"], s["wall"]
    rust = sum(t[k] for k in ("rapier", "friction_and_tick", "push_other", "sensing", "fit", "task"))
    physics = t["rapier"] + t["friction_and_tick"]
    print(
        f"single env, 1 thread, Python loop: {steps / wall:.1f} steps/s; "
        f"{s['robot_s'] / wall:.2f} robot-seconds per wall second (transit included), "
        f"{s['physics_s'] / wall:.2f} simulated physics seconds per wall second"
    )
    print(
        f"  {s['idle'] / steps:.0%} of the random pushes were not executed (line-up or end out of reach, line-up "
        f"blocked, or nothing met): most simulate nothing and are not followed by a localization; "
        f"{t['ticks'] / steps:.0f} control ticks per step on average"
    )
    print("  time split of the single-env run:")
    for name, v in [
        ("rapier2d steps", t["rapier"]),
        ("friction model, servo, rest of the ticks", t["friction_and_tick"]),
        ("push primitive outside the ticks", t["push_other"]),
        ("sensing (scan, trace)", t["sensing"]),
        ("LM fits (shape, localization)", t["fit"]),
        ("task (trials, obs, info)", t["task"]),
        ("Python, bindings, infos", wall - rust),
    ]:
        print(f"    {name:42} {v / steps * 1e3:7.2f} ms/step  {v / wall:6.1%}")
    print(
        f"    {'physics (rapier + friction model + ticks)':42} {physics / steps * 1e3:7.2f} ms/step  "
        f"{physics / wall:6.1%}"
    )
    in_env = t["rapier_steps"] / t["rapier"] if t["rapier"] else float("nan")
    print(
        f"  rapier2d: {in_env:,.0f} steps/s inside the env; the bare scene (object + fingertip, the contact "
        f"loaded on {s['rapier_bare_loaded']:.0%} of its steps, no friction model) "
        f"{s['rapier_bare_steps_per_s']:,.0f} steps/s, i.e. at most "
        f"{s['rapier_bare_steps_per_s'] * s['dt']:.0f} simulated s per wall s at dt = {s['dt'] * 1e3:g} ms; "
        f"whole ticks run at {t['ticks'] / physics:,.0f} ticks/s"
    )


def _print_vector_envs(scenario: str, steps: int, seed: int) -> None:
    """The vector env's rates on 1 and 2 threads at 2 to 32 envs, and the machine's own scaling."""
    for num in (2, 4, 8, 16, 32):
        # the same seeds and actions on 1 and 2 threads: the same work
        r1, r2, ticks = vector_env(scenario, num, max(2 * steps, 50 * num), seed)
        print(
            f"vector env, {num} envs: {r1:6.1f} steps/s on 1 thread, {r2:6.1f} on 2 "
            f"({r2 / r1:.2f}×); {ticks:.0f} control ticks per step"
        )
    ceiling = two_independent_envs(scenario, 2 * steps, seed)
    print(
        f"  the machine's own scaling on this workload (2 threads, each its own env, no batch barrier): {ceiling:.2f}×"
    )


def _print_pusht(
    s, has_pusht: bool, pusht_rate: float, ratio: float, ratio_seeds: int, scenario: str, steps: int, seed: int
):
    """gym-pusht's rate beside the single env's, over ``ratio_seeds`` more action seeds."""
    if not has_pusht:
        print("gym-pusht: not installed (pip install gym-pusht to compare in the same run)")
    else:
        print(
            f"gym-pusht PushT-v0 (state obs, run in alternating chunks with the single env above): "
            f"{pusht_rate:.0f} steps/s = {pusht_rate * 0.1:.1f} simulated s per wall s; "
            f"PMETPush-v0 {s['physics_s'] / s['wall']:.2f} ({ratio:.2f}×)"
        )
        if ratio_seeds:
            # the random actions' mix of executed and idle pushes changes our rate with the seed
            ratios = [ratio] + [pusht_ratio(scenario, steps, seed + k) for k in range(1, ratio_seeds + 1)]
            print(
                f"  the same comparison with seeds {seed}..{seed + ratio_seeds}: "
                + ", ".join(f"{r:.2f}×" for r in ratios)
                + f" (median {np.median(ratios):.2f}×)"
            )


def main(scenario: str = "peanut", steps: int = 300, growth_steps: int = 0, seed: int = 0, ratio_seeds: int = 3) -> int:
    print(
        f"PMETPush-v0 throughput, random actions on '{scenario}', {os.cpu_count()} cores "
        f"(one run; every figure below comes from it)"
    )
    m = memory(scenario, 32, 0, seed)  # first, before other runs leave freed memory behind
    try:
        import gym_pusht  # noqa: F401

        has_pusht = True
    except ImportError:
        has_pusht = False
    # the single env and gym-pusht in alternating chunks: their ratio is the target's
    s, pusht_rate, ratio = versus_pusht(scenario, steps, seed, has_pusht)
    _print_single_env(s, steps)
    _print_vector_envs(scenario, steps, seed)
    _print_pusht(s, has_pusht, pusht_rate, ratio, ratio_seeds, scenario, steps, seed)
    print(f"memory: {m['per_env'] / 2**20:.2f} MiB RSS per env (32-env vector env after reset)")
    if growth_steps:
        m = memory(scenario, 32, growth_steps, seed)
        first = m["curve"][0][1]
        print(
            "  RSS over "
            + ", ".join(f"{n // 1000}k: {(r - first) / 2**20:+.1f}" for n, r in m["curve"])
            + " MiB (relative to the first point)"
        )
    return 0
