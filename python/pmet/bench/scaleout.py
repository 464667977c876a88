"""``pmet bench-sweep``: a sweep on a local Ray runtime of 1 worker against 2, side by side, and
the numbers that bound its scaling on a cluster: the work per trial, the size of a trial's
result, and Ray's scheduling cost per task (needs the ``ray`` extra)."""

from __future__ import annotations

import json
import os
import pickle
import statistics
import tempfile
import time
from typing import Any, Dict, Sequence

__all__ = ["main"]


def _noop(x: int) -> int:
    return x


def _warm(hold_s: float) -> int:
    """Import what a trial needs and hold the worker a moment, so that each of the warm-up tasks
    lands on its own worker."""
    import pmet.evaluation  # noqa: F401
    import pmet.scale.ray  # noqa: F401

    time.sleep(hold_s)
    return os.getpid()


def _files(d: str) -> Dict[str, bytes]:
    return {n: open(os.path.join(d, n), "rb").read() for n in sorted(os.listdir(d))}


def _serial_run(specs, trials: int, iterations: int):
    """The sweep in this process, trial by trial: its documents, each agent's work per trial,
    the records' JSON and pickle sizes and the wall time."""
    from pmet.agents.registry import resolve_agent
    from pmet.evaluation.results import document
    from pmet.evaluation.runner import run_trial

    work: Dict[str, list] = {s.agent: [] for s in specs}
    sizes_json, sizes_pickle = [], []
    t0 = time.perf_counter()
    docs = []
    for s in specs:
        spec = resolve_agent(s.agent)
        runs = []
        for t in range(trials):
            t1 = time.perf_counter()
            rec, _ = run_trial(spec, s.scenario, iterations, s.max_pushes, s.action_mode, t, s.seed)
            work[s.agent].append(time.perf_counter() - t1)
            sizes_json.append(len(json.dumps(rec)))
            sizes_pickle.append(len(pickle.dumps(rec)))
            runs.append(rec)
        docs.append(
            document(
                spec.label, s.scenario, trials, iterations, s.seed, s.max_pushes, s.action_mode, runs, spec.privileged
            )
        )
    serial = time.perf_counter() - t0
    return docs, work, sizes_json, sizes_pickle, serial


def _ray_rounds(kw, reference, rounds: int, tasks: int, tmp: str):
    """The sweep on fresh local Ray runtimes of 1 and 2 workers, ``rounds`` times, the order
    reversing; and on 2 workers the cost per no-op task. Returns the times, the start-up times,
    whether every side wrote the reference files, the cost per task and the round trip."""
    import ray

    from pmet.evaluation.sweep import sweep

    times: Dict[int, list] = {1: [], 2: []}
    startup: Dict[int, list] = {1: [], 2: []}
    same = True
    for r in range(rounds):
        for w in (1, 2) if r % 2 == 0 else (2, 1):
            t1 = time.perf_counter()
            ray.init(num_cpus=w, include_dashboard=False, logging_level="ERROR", log_to_driver=False)
            warm = ray.remote(num_cpus=1)(_warm)
            pids = set(ray.get([warm.remote(0.5) for _ in range(w)]))
            startup[w].append(time.perf_counter() - t1)
            assert len(pids) == w, pids
            out = os.path.join(tmp, f"ray{w}-{r}")
            t1 = time.perf_counter()
            sweep(**kw, out=out, backend="ray", progress=False)
            times[w].append(time.perf_counter() - t1)
            if w == 2 and r == 0:
                noop = ray.remote(num_cpus=1)(_noop)
                ray.get([noop.remote(i) for i in range(50)])  # workers warm
                t1 = time.perf_counter()
                ray.get([noop.remote(i) for i in range(tasks)])
                per_task = (time.perf_counter() - t1) / tasks
                t1 = time.perf_counter()
                for i in range(200):
                    ray.get(noop.remote(i))
                round_trip = (time.perf_counter() - t1) / 200
            ray.shutdown()
            same = same and _files(out) == reference
    return times, startup, same, per_task, round_trip


def _print_figures(fig, agents, scenarios, seeds, trials: int, iterations: int, tasks: int) -> None:
    """The benchmark's table."""
    serial, times, per_task, round_trip, same = (
        fig["serial_s"],
        {1: fig["one_worker_s"], 2: fig["two_workers_s"]},
        fig["per_task_overhead_s"],
        fig["round_trip_s"],
        fig["files_identical"],
    )
    n_tasks = fig["tasks"]
    print(
        f"sweep: {len(agents)} agents × {len(scenarios)} scenarios × {len(seeds)} seeds × {trials} trials × "
        f"{iterations} iterations = {n_tasks} tasks"
    )
    print("| figure | value |\n|---|---|")
    print(f"| in this process, no Ray, trial after trial | {serial:.1f} s |")
    print(f"| Ray, 1 worker (each round) | {', '.join(f'{x:.1f}' for x in times[1])} s |")
    print(f"| Ray, 2 workers (each round) | {', '.join(f'{x:.1f}' for x in times[2])} s |")
    print(f"| speed-up, 2 workers over 1 (means) | {fig['speedup']:.2f}× |")
    print(
        f"| Ray start-up and warm workers (ray.init, pmet imported; not in the times above) | {fig['ray_startup_s'][1]:.1f} s (1 CPU), "
        f"{fig['ray_startup_s'][2]:.1f} s (2 CPUs) |"
    )
    print(
        "| work per trial, mean | "
        + ", ".join(f"{a} {v * 1e3:.0f} ms" for a, v in fig["work_per_trial_s"].items())
        + f"; all {fig['work_per_trial_all_s'] * 1e3:.0f} ms, longest {fig['work_per_trial_max_s'] * 1e3:.0f} ms |"
    )
    print(
        f"| result per trial, mean | {fig['result_bytes_json']:.0f} B as JSON, {fig['result_bytes_pickle']:.0f} B "
        "pickled |"
    )
    print(
        f"| scheduling cost per task ({tasks} no-op tasks at once, 2 workers) | {per_task * 1e6:.0f} µs |\n"
        f"| round trip of one no-op task (200 one after another) | {round_trip * 1e3:.2f} ms |"
    )
    print(f"| results files identical to the local run, every side | {'yes' if same else 'NO'} |")


def main(
    agents: Sequence[str] = ("manipulation_map", "random"),
    scenarios: Sequence[str] = ("peanut", "kidney"),
    seeds: Sequence[int] = (0, 1),
    trials: int = 10,
    iterations: int = 10,
    rounds: int = 2,
    tasks: int = 2000,
) -> Dict[str, Any]:
    """Run the sweep agents × scenarios × seeds (``trials`` × ``iterations`` each) once in this
    process, trial by trial, timing each trial and measuring its record (JSON and pickle
    bytes); then ``rounds`` times on a fresh local Ray runtime of 1 worker and of 2 workers,
    the order reversing every round (1 2, 2 1, ...), timing the sweep on warm workers (Ray's
    start-up and one task per worker importing pmet apart)
    and checking that every side writes the same files as the local run; then ``tasks`` no-op
    tasks on 2 workers, submitted at once (the scheduling cost per task) and 200 one after the
    other (the round trip). Prints a table and returns the figures."""

    from pmet.evaluation.protocol import RunSpec
    from pmet.evaluation.sweep import write_sweep

    kw = dict(agents=list(agents), scenarios=list(scenarios), seeds=list(seeds), trials=trials, iterations=iterations)
    specs = [RunSpec(a, sc, trials, iterations, sd) for a in agents for sc in scenarios for sd in seeds]
    n_tasks = len(specs) * trials
    docs, work, sizes_json, sizes_pickle, serial = _serial_run(specs, trials, iterations)
    with tempfile.TemporaryDirectory() as tmp:
        write_sweep(os.path.join(tmp, "local"), docs)  # what pmet sweep without --ray writes
        reference = _files(os.path.join(tmp, "local"))
        times, startup, same, per_task, round_trip = _ray_rounds(kw, reference, rounds, tasks, tmp)
    all_work = [x for v in work.values() for x in v]
    fig = {
        "tasks": n_tasks,
        "serial_s": serial,
        "work_per_trial_s": {a: statistics.mean(v) for a, v in work.items()},
        "work_per_trial_all_s": statistics.mean(all_work),
        "work_per_trial_max_s": max(all_work),
        "result_bytes_json": statistics.mean(sizes_json),
        "result_bytes_pickle": statistics.mean(sizes_pickle),
        "one_worker_s": times[1],
        "two_workers_s": times[2],
        "speedup": statistics.mean(times[1]) / statistics.mean(times[2]),
        "ray_startup_s": {w: statistics.mean(v) for w, v in startup.items()},
        "per_task_overhead_s": per_task,
        "round_trip_s": round_trip,
        "files_identical": same,
    }
    _print_figures(fig, agents, scenarios, seeds, trials, iterations, tasks)
    return fig
