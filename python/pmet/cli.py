"""The ``pmet`` command line.

- ``pmet eval``: the seeded evaluation of an agent in the paper's protocol (the README's main
  job: the manipulation-map baseline on ``peanut``, 10 trials × 10 iterations).
- ``pmet compare A B``: two agents on the same seeds, the paired difference with a CI.
- ``pmet train ppo|sac-her``: train a Stable-Baselines3 learner (the ``rl`` extra; :mod:`pmet.rl`).
- ``pmet benchmark-learners``: train both learners and compare them, random and the baseline.
- ``pmet demo``: a demonstration series of pushes on a scenario.
- ``pmet bench``: physics cost and the small-push overshoot, printed as figures.
- ``pmet perception``: shape and localization accuracy, noise degradation, cost.
- ``pmet serve``: the HTTP/JSON environment server (gym-http-api v1 compatible).
- ``pmet bench-server``: its load benchmark against in-process stepping.
- ``pmet scenarios`` / ``pmet scenario NAME``: list the shipped scenarios / print one in full.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import sys
import time

import numpy as np

import pmet
from pmet.errors import PmetError


def _demo(args: argparse.Namespace) -> int:
    sim = pmet.Sim(args.scenario, seed=args.seed)
    rng = np.random.default_rng(args.seed)
    print(f"pmet {pmet.__version__}: {args.pushes} pushes on '{args.scenario}' (seed {args.seed}), "
          f"{sim.mass * 1e3:.0f} g, {len(sim.support_cells()['x'])} support cells")
    print(f"{'#':>3} {'u':>5} {'len mm':>7} {'status':>10} {'travel mm':>9} {'dx mm':>7} {'dy mm':>7} "
          f"{'dth deg':>8} {'F mean N':>8} {'robot s':>7} {'wall ms':>7}")
    rows = []
    for k in range(args.pushes):
        u = float(rng.uniform(0, 1))
        length = float(rng.choice([0.002, 0.005, 0.01, 0.02]))
        p, n = sim.surface_point(u)
        t0 = time.perf_counter()
        r = sim.push(p, n, length)
        wall = (time.perf_counter() - t0) * 1e3
        print(f"{k:>3} {u:5.2f} {length * 1e3:7.1f} {r.status:>10} {r.object_travel * 1e3:9.3f} "
              f"{r.delta_table[0] * 1e3:7.3f} {r.delta_table[1] * 1e3:7.3f} {np.degrees(r.delta_table[2]):8.3f} "
              f"{r.force_est.mean:8.3f} {r.robot_time:7.3f} {wall:7.2f}")
        rows.append({"u": u, "length": length, "status": r.status, "delta_table": r.delta_table.tolist(),
                     "robot_time": r.robot_time})
        if not r.object_in_workspace:
            print("object left the workspace; stopping")
            break
    x, y, th = sim.object_pose
    print(f"final pose: x={x * 1e3:.2f} mm  y={y * 1e3:.2f} mm  theta={np.degrees(th):.2f} deg; "
          f"robot time {sim.robot_time:.2f} s")
    if args.output:
        with open(args.output, "w") as f:
            json.dump({"scenario": args.scenario, "seed": args.seed, "pushes": rows}, f, indent=2)
        print(f"wrote {args.output}")
    return 0


def _count(text: str) -> int:
    """argparse type: a non-negative integer."""
    n = int(text)
    if n < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {n}")
    return n


def _tick_check() -> None:
    """The control tick, rapier's solver iterations and the speculative contact distance against
    a 0.5 ms tick with 4 iterations and the default distance: the largest change of a 10 mm
    push's outcome over 28 pushes (4 scenarios; 5 push points along the normal, 2 tilted by
    0.3 rad)."""
    cases = [(name, u, tilt) for name in ("peanut", "kidney", "ellipse", "peanut-sticky-small")
             for u, tilt in ((0.1, 0.0), (0.3, 0.0), (0.45, 0.0), (0.6, 0.0), (0.8, 0.0), (0.2, 0.3), (0.7, -0.3))]
    default = pmet.load_scenario("peanut")["physics"]
    pred = default["contact_prediction"]
    one, per = default["finger_contact"], "per_segment"
    configs = [(0.0005, 4, pred, one), (0.001, 4, pred, one), (0.002, 4, pred, one), (0.002, 1, pred, one),
               (0.0025, 1, pred, one), (0.0028, 1, pred, one), (0.0029, 1, pred, one),
               (0.004, 1, pred, one), (0.0025, 1, 0.0001, one),
               (0.0025, 1, 0.00005, one), (0.0025, 1, 0.00003, one), (0.0025, 1, pred, per),
               (0.0005, 4, pred, per)]
    print(f"control tick, solver iterations, speculative contact distance, finger contact: {len(cases)} pushes "
          f"of 10 mm ({', '.join(dict.fromkeys(c[0] for c in cases))}) against a 0.5 ms tick with 4 iterations "
          f"(default: {default['control_dt'] * 1e3:g} ms, {default['solver_iterations']} iteration(s), "
          f"{pred * 1e3:g} mm, {one} contact):")
    base = {name: pmet.load_scenario(name) for name, _, _ in cases}
    ref = None  # the outcomes of the first configuration
    for dt, iters, p_, contact in configs:
        rows, bad, ticks = [], 0, 0
        for name, u, tilt in cases:
            sc = copy.deepcopy(base[name])
            sc["physics"].update(control_dt=dt, solver_iterations=iters, contact_prediction=p_,
                                 finger_contact=contact)
            tsim = pmet.Sim(sc, seed=4)
            tsim.set_object_pose((0.0, 0.0, 0.0))
            p, n = tsim.surface_point(u)
            c, s_ = np.cos(tilt), np.sin(tilt)
            r = tsim.push(p, (c * n[0] - s_ * n[1], s_ * n[0] + c * n[1]), 0.01)
            rows.append(r.delta_table)
            bad += r.status != "ok"
            ticks += r.ticks
        rows = np.array(rows)
        ref = rows if ref is None else ref
        d = rows - ref
        print(f"  {dt * 1e3:g} ms, {iters} iteration(s), {p_ * 1e3:g} mm, {contact}: max |dpos| "
              f"{np.hypot(d[:, 0], d[:, 1]).max() * 1e3:.3f} mm, max |dtheta| {np.degrees(np.abs(d[:, 2]).max()):.3f} deg; "
              f"{bad} of {len(cases)} pushes not ok; {ticks} control ticks")


def _bench(args: argparse.Namespace) -> int:
    """Physics cost per tick and per 20 mm push, and the overshoot of short pushes."""
    print(f"pmet {pmet.__version__} physics benchmark, scenario '{args.scenario}' ({args.repeats} repeats)")
    sim = pmet.Sim(args.scenario, seed=0)
    start = sim.object_pose
    walls, ticks, steps = [], 0, 0
    for k in range(args.repeats):
        sim.set_object_pose(start)
        p, n = sim.surface_point((0.1 + 0.37 * k) % 1.0)
        t0 = time.perf_counter()
        r = sim.push(p, n, 0.02)
        walls.append(time.perf_counter() - t0)
        ticks += r.ticks
        steps += r.physics_steps
    w = np.array(walls)
    print(f"20 mm push at 20 mm/s: wall median {np.median(w) * 1e3:.2f} ms (min {w.min() * 1e3:.2f}, "
          f"max {w.max() * 1e3:.2f}); {ticks / len(w):.0f} control ticks, {steps / len(w):.0f} rapier steps per push")
    print(f"per control tick (servo + friction + rapier step + sensing): {w.sum() / ticks * 1e6:.2f} us")
    from pmet.agents import ManipulationMap

    a = np.linspace(0, 2 * np.pi, 100, endpoint=False)
    pts = np.stack([0.05 * np.cos(a), 0.05 * np.sin(a)], axis=1)
    m = ManipulationMap(pts, -pts / 0.05, seed=0, min_max_length=0.03)  # every point at 30 mm (60 lengths)
    cp = pts[::3]
    reps = 200
    t0 = time.perf_counter()
    for _ in range(reps):
        m.best_push((0.0, 0.0, 0.0), (0.01, -0.015, 0.4), cp)
    print(f"planner decision, 100 push points x 60 lengths ({len(cp)} control points), via Python: "
          f"{(time.perf_counter() - t0) / reps * 1e6:.1f} us")
    print()
    print("small-push overshoot on 'disc' through the centre (object travel vs commanded length):")
    print(f"{'length mm':>9} {'object mm':>9} {'overshoot %':>11} {'finger max mm':>13}")
    disc = pmet.Sim("disc", seed=0)
    for length in [0.0005, 0.001, 0.002, 0.003, 0.005, 0.01, 0.02]:
        over = []
        fmax = []
        for k in range(4):
            disc.set_object_pose((0.0, 0.0, 0.0))
            p, n = disc.surface_point(0.125 * k)
            r = disc.push(p, n, length)
            over.append(r.object_travel / length - 1.0)
            fmax.append(r.max_travel)
        print(f"{length * 1e3:9.1f} {np.mean(over) * length * 1e3 + length * 1e3:9.3f} "
              f"{np.mean(over) * 100:11.1f} {np.mean(fmax) * 1e3:13.3f}")
    print()
    _tick_check()
    print()
    from pmet.bench_env import main as bench_env_main

    return bench_env_main(args.scenario, args.steps, args.memory_steps, ratio_seeds=args.ratio_seeds)


def _eval(args: argparse.Namespace) -> int:
    import os

    from pmet.evaluate import evaluate, print_table

    out = args.output or os.path.join("results", f"eval-{args.agent.replace(':', '_').replace('/', '_')}-{args.scenario}-seed{args.seed}.json")
    os.makedirs(os.path.dirname(out) or ".", exist_ok=True)
    r = evaluate(args.agent, args.scenario, args.trials, args.iterations, args.seed, args.max_pushes, args.action_mode,
                 output=out, progress=not args.quiet)
    print_table(r)
    print(f"wrote {out} (wall time {r['wall_time']:.1f} s, not in the file)")
    if args.plot:
        from pmet.plots import learning_curve

        learning_curve(r, args.plot)
        print(f"wrote {args.plot}")
    if args.map_plot and r.get("final_map") is not None:
        from pmet.plots import manipulation_map

        manipulation_map(r["final_map"], r["final_control_points"], args.map_plot,
                         title=f"final map, {args.scenario}, trial {args.trials}")
        print(f"wrote {args.map_plot}")
        m = r["final_map"]
        x = m.push_points[:, 0]
        rot = np.degrees(np.abs(m.q[:, 2]) * 1e-3)  # degrees per millimetre pushed
        parts = [("x < -20 mm", x < -0.02), ("|x| < 20 mm", np.abs(x) < 0.02), ("x > 20 mm", x > 0.02)]
        print("final map, mean |rotation| per mm pushed (model frame): "
              + ", ".join(f"{name}: {rot[sel].mean():.3f} deg/mm" for name, sel in parts if sel.any()))
    return 0


def _compare(args: argparse.Namespace) -> int:
    from pmet.evaluate import evaluate, paired_difference, print_table

    docs = []
    for agent in (args.a, args.b):
        r = evaluate(agent, args.scenario, args.trials, args.iterations, args.seed, args.max_pushes, args.action_mode,
                     progress=not args.quiet)
        print_table(r)
        docs.append(r)
    d = paired_difference(docs[0], docs[1], args.seed)
    lo, hi = d["ci95"]
    print(f"paired difference of mean pushes per iteration ({args.a} − {args.b}) over {args.trials} trials: "
          f"{d['mean_difference']:.2f} (95% CI {lo:.2f} to {hi:.2f})")
    return 0


def _serve(args: argparse.Namespace) -> int:
    cfg = {"host": args.host, "port": args.port, "token": args.token or None, "max_envs": args.max_envs,
           "idle_timeout_s": args.idle_timeout, "request_timeout_s": args.request_timeout,
           "body_limit_bytes": args.body_limit, "workers": args.workers, "log_requests": args.log}
    try:
        pmet._core.serve(json.dumps(cfg))
    except KeyboardInterrupt:
        pass
    print("pmet serve: stopped", flush=True)
    return 0


def _rl(args: argparse.Namespace) -> int:
    from pmet import rl

    if args.cmd == "train":
        fn = rl.train_ppo if args.algo == "ppo" else rl.train_sac_her
        out = args.out or f"results/{args.algo.replace('-', '_')}-{args.scenario}-seed{args.seed}"
        fn(args.scenario, args.pushes or (50_000 if args.algo == "ppo" else 25_000), args.seed, out, args.threads)
        print(f"evaluate it with: pmet eval --agent sb3:{out} --scenario {args.scenario}")
        return 0
    rl.benchmark_learners(args.scenario, args.ppo_pushes, args.sac_pushes, args.seed, args.eval_seed, args.trials,
                          args.iterations, args.out, args.docs or None, args.threads, progress=not args.quiet,
                          reuse_models=args.reuse_models)
    return 0


def _add_rl_parsers(sub) -> None:
    t = sub.add_parser("train", help="train PPO or SAC+HER (needs pip install \"pmet[rl]\")")
    t.add_argument("algo", choices=["ppo", "sac-her"])
    t.add_argument("--scenario", default="peanut")
    t.add_argument("--pushes", type=int, help="budget in env steps (default 50000 for ppo, 25000 for sac-her)")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--out", help="output directory (default results/ALGO-SCENARIO-seedN)")
    t.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    b = sub.add_parser("benchmark-learners", help="train PPO and SAC+HER, evaluate them, random and the baseline")
    b.add_argument("--scenario", default="peanut")
    b.add_argument("--ppo-pushes", type=int, default=50_000)
    b.add_argument("--sac-pushes", type=int, default=25_000)
    b.add_argument("--seed", type=int, default=0, help="training seed")
    b.add_argument("--eval-seed", type=int, default=0)
    b.add_argument("--trials", type=int, default=10)
    b.add_argument("--iterations", type=int, default=10)
    b.add_argument("--out", default="results/learners")
    b.add_argument("--docs", default="docs", help="where the results JSON and plot go ('' for none)")
    b.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    b.add_argument("--quiet", action="store_true", help="no progress bar")
    b.add_argument("--reuse-models", action="store_true",
                   help="evaluate the models already trained in --out (same budget and seed) instead of retraining")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="pmet", description="PMET pushing-table simulator")
    sub = ap.add_subparsers(dest="cmd", required=True)
    for name, help_ in [("eval", "evaluate an agent in the paper's protocol"), ("compare", "compare two agents")]:
        e = sub.add_parser(name, help=help_)
        if name == "eval":
            e.add_argument("--agent", default="manipulation_map",
                           help="manipulation_map, random, sb3:PATH (a pmet train directory) or module:callable")
            e.add_argument("--output", help="results JSON (default results/eval-AGENT-SCENARIO-seedN.json)")
            e.add_argument("--plot", help="write the learning curve (PNG)")
            e.add_argument("--map-plot", help="write the final manipulation map as T glyphs (PNG)")
        else:
            e.add_argument("a")
            e.add_argument("b")
        e.add_argument("--scenario", default="peanut")
        e.add_argument("--trials", type=int, default=10)
        e.add_argument("--iterations", type=int, default=10)
        e.add_argument("--seed", type=int, default=0)
        e.add_argument("--max-pushes", type=int, default=50)
        e.add_argument("--action-mode", default="continuous", choices=["continuous", "discrete"])
        e.add_argument("--quiet", action="store_true", help="no progress bar")
    d = sub.add_parser("demo", help="a demonstration series of pushes")
    d.add_argument("--scenario", default="peanut")
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--pushes", type=int, default=10)
    d.add_argument("--output", help="write the pushes as JSON to this file")
    b = sub.add_parser("bench", help="physics cost, small-push overshoot, the tick check, env and vector-env throughput")
    b.add_argument("--scenario", default="peanut")
    b.add_argument("--repeats", type=int, default=20)
    b.add_argument("--steps", type=int, default=500, help="env steps of the single-env throughput run")
    b.add_argument("--memory-steps", type=int, default=0,
                   help="also step a 32-env vector env this many steps, printing its RSS (e.g. 100000)")
    b.add_argument("--ratio-seeds", type=_count, default=3,
                   help="repeat the gym-pusht comparison with this many more action seeds (0: none)")
    pe = sub.add_parser("perception", help="shape and localization accuracy and cost")
    pe.add_argument("--seeds", type=int, default=20)
    pe.add_argument("--poses", type=int, default=200)
    sv = sub.add_parser("serve", help="run the HTTP/JSON environment server (gym-http-api v1 compatible)")
    sv.add_argument("--host", default="127.0.0.1", help="bind address (default loopback; others need --token)")
    sv.add_argument("--port", type=int, default=5000, help="TCP port (0: a free one; the address is printed)")
    sv.add_argument("--token", default=os.environ.get("PMET_TOKEN"),
                    help="bearer token required of every request (default: $PMET_TOKEN)")
    sv.add_argument("--max-envs", type=int, default=64, help="live instance limit")
    sv.add_argument("--idle-timeout", type=float, default=600.0, help="close instances idle this long, s")
    sv.add_argument("--request-timeout", type=float, default=60.0, help="per-request time limit, s")
    sv.add_argument("--body-limit", type=int, default=1 << 20, help="request body limit, bytes")
    sv.add_argument("--workers", type=int, default=0, help="env computations at once (0: the number of cores)")
    sv.add_argument("--log", action="store_true", help="log every request to stderr")
    bs = sub.add_parser("bench-server", help="load benchmark of the server against in-process stepping")
    bs.add_argument("--clients", type=int, default=32)
    bs.add_argument("--steps", type=int, default=200)
    bs.add_argument("--seed", type=int, default=0)
    bs.add_argument("--url", help="an already running server (default: start one)")
    _add_rl_parsers(sub)
    sub.add_parser("scenarios", help="list the shipped scenarios")
    s = sub.add_parser("scenario", help="print a scenario with every default written out")
    s.add_argument("name")
    args = ap.parse_args(argv)
    try:
        if args.cmd == "demo":
            return _demo(args)
        if args.cmd == "eval":
            return _eval(args)
        if args.cmd == "compare":
            return _compare(args)
        if args.cmd in ("train", "benchmark-learners"):
            return _rl(args)
        if args.cmd == "bench":
            return _bench(args)
        if args.cmd == "perception":
            from pmet.bench_perception import main as perception_main

            return perception_main(args.seeds, args.poses)
        if args.cmd == "serve":
            return _serve(args)
        if args.cmd == "bench-server":
            from pmet.bench_server import main as bench_server_main

            return bench_server_main(args.clients, args.steps, args.seed, args.url, os.environ.get("PMET_TOKEN"))
        if args.cmd == "scenarios":
            for name in pmet.scenarios():
                print(f"{name:22} {pmet.load_scenario(name)['description']}")
            return 0
        if args.cmd == "scenario":
            print(json.dumps(pmet.load_scenario(args.name), indent=2))
            return 0
    except PmetError as e:
        print(f"pmet: error: {e}", file=sys.stderr)
        return 2
    return 1


if __name__ == "__main__":
    sys.exit(main())
