"""The ``pmet`` command line.

- ``pmet eval``: the seeded evaluation of an agent in the paper's protocol (the README's main
  job: the manipulation-map baseline on ``peanut``, 10 trials × 10 iterations).
- ``pmet compare A B``: two agents on the same seeds, the paired difference with a CI.
- ``pmet sweep``: agents × scenarios × seeds, one results file per run and a summary table;
  with ``--ray`` (also on ``pmet eval``) the trials run as Ray tasks (:mod:`pmet.scale.ray`).
- ``pmet train ppo|sac-her|tqc-her``: train a Stable-Baselines3 learner (the ``rl`` extra;
  :mod:`pmet.learn`), on one env or on the native vector env (``--num-envs``).
- ``pmet bench-train``: PPO's training pushes per second, one env against the vector env.
- ``pmet benchmark-learners``: train the learners at their budgets and compare them, random and
  the baseline, on the tolerance ladder.
- ``pmet bench-sweep``: a sweep on 1 Ray worker against 2, and Ray's cost per task.
- ``pmet collect``: an agent's evaluation trials as a Minari dataset; ``pmet train-bc``:
  behaviour cloning from one (:mod:`pmet.scale.minari`).
- ``pmet demo``: a demonstration series of pushes on a scenario.
- ``pmet bench``: physics cost and the small-push overshoot, printed as figures.
- ``pmet perception``: shape and localization accuracy, noise degradation, cost.
- ``pmet serve``: the HTTP/JSON environment server (gym-http-api v1 compatible).
- ``pmet bench-server``: its load benchmark against in-process stepping.
- ``pmet scenarios`` / ``pmet scenario NAME``: list the shipped scenarios / print one in full.
"""

from __future__ import annotations

import argparse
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
    print(
        f"pmet {pmet.__version__}: {args.pushes} pushes on '{args.scenario}' (seed {args.seed}), "
        f"{sim.mass * 1e3:.0f} g, {len(sim.support_cells()['x'])} support cells"
    )
    print(
        f"{'#':>3} {'u':>5} {'len mm':>7} {'status':>10} {'travel mm':>9} {'dx mm':>7} {'dy mm':>7} "
        f"{'dth deg':>8} {'F mean N':>8} {'robot s':>7} {'wall ms':>7}"
    )
    rows = []
    for k in range(args.pushes):
        u = float(rng.uniform(0, 1))
        length = float(rng.choice([0.002, 0.005, 0.01, 0.02]))
        p, n = sim.surface_point(u)
        t0 = time.perf_counter()
        r = sim.push(p, n, length)
        wall = (time.perf_counter() - t0) * 1e3
        print(
            f"{k:>3} {u:5.2f} {length * 1e3:7.1f} {r.status:>10} {r.object_travel * 1e3:9.3f} "
            f"{r.delta_table[0] * 1e3:7.3f} {r.delta_table[1] * 1e3:7.3f} {np.degrees(r.delta_table[2]):8.3f} "
            f"{r.force_est.mean:8.3f} {r.robot_time:7.3f} {wall:7.2f}"
        )
        rows.append(
            {
                "u": u,
                "length": length,
                "status": r.status,
                "delta_table": r.delta_table.tolist(),
                "robot_time": r.robot_time,
            }
        )
        if not r.object_in_workspace:
            print("object left the workspace; stopping")
            break
    x, y, th = sim.object_pose
    print(
        f"final pose: x={x * 1e3:.2f} mm  y={y * 1e3:.2f} mm  theta={np.degrees(th):.2f} deg; "
        f"robot time {sim.robot_time:.2f} s"
    )
    if args.output:
        with open(args.output, "w") as f:
            json.dump({"scenario": args.scenario, "seed": args.seed, "pushes": rows}, f, indent=2)
        print(f"wrote {args.output}")
    return 0


def _int_at_least(low: int, what: str):
    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
        if n < low:
            raise argparse.ArgumentTypeError(f"must be {what}, got {n}")
        return n

    parse.__name__ = what  # argparse names the type in its messages
    return parse


_count = _int_at_least(0, "a non-negative integer")
_positive = _int_at_least(1, "a positive integer")


def _seed(text: str) -> int:
    n = _count(text)
    if n >= 2**63:
        raise argparse.ArgumentTypeError(f"must be below 2**63, got {n}")
    return n


def _scenario(text: str) -> str:
    """argparse type: a shipped scenario name or a scenario JSON file that loads."""
    if text in pmet.scenarios():
        return text
    if text.endswith(".json") and os.path.isfile(text):
        try:
            pmet.load_scenario(text)
        except PmetError as e:
            raise argparse.ArgumentTypeError(str(e)) from None
        return text
    raise argparse.ArgumentTypeError(
        f"unknown scenario {text!r}: a shipped name ({', '.join(pmet.scenarios())}) or a scenario JSON file"
    )


def _comma_list(parse, what: str):
    """argparse type: comma-separated items, each parsed by ``parse``; at least one."""

    def parse_list(text: str) -> list:
        items = [parse(t.strip()) for t in text.split(",") if t.strip()]
        if not items:
            raise argparse.ArgumentTypeError(f"need at least one {what}")
        return items

    parse_list.__name__ = f"comma-separated {what}s"
    return parse_list


_scenario_list = _comma_list(_scenario, "scenario")
"""argparse type: comma-separated scenarios, each as :func:`_scenario`."""


def _bench(args: argparse.Namespace) -> int:
    from pmet.bench.physics import main as bench_main

    return bench_main(args.scenario, args.repeats, args.steps, args.memory_steps, args.ratio_seeds)


def _eval(args: argparse.Namespace) -> int:
    from pmet.evaluation.protocol import results_name
    from pmet.evaluation.report import print_table
    from pmet.evaluation.runner import evaluate

    out = args.output or os.path.join(
        "results",
        results_name(
            args.agent, args.scenario, args.trials, args.iterations, args.seed, args.max_pushes, args.action_mode
        ),
    )
    os.makedirs(os.path.dirname(out) or ".", exist_ok=True)
    r = evaluate(
        args.agent,
        args.scenario,
        args.trials,
        args.iterations,
        args.seed,
        args.max_pushes,
        args.action_mode,
        output=out,
        progress=not args.quiet,
        **_backend(args),
    )
    print_table(r)
    print(f"wrote {out} (wall time {r['wall_time']:.1f} s, not in the file)")
    if args.plot:
        from pmet.plots import learning_curve

        learning_curve(r, args.plot)
        print(f"wrote {args.plot}")
    if args.map_plot and r.get("final_map") is not None:
        from pmet.plots import manipulation_map

        manipulation_map(
            r["final_map"],
            r["final_control_points"],
            args.map_plot,
            title=f"final map, {args.scenario}, trial {args.trials}",
        )
        print(f"wrote {args.map_plot}")
        m = r["final_map"]
        x = m.push_points[:, 0]
        rot = np.degrees(np.abs(m.q[:, 2]) * 1e-3)  # degrees per millimetre pushed
        parts = [("x < -20 mm", x < -0.02), ("|x| < 20 mm", np.abs(x) < 0.02), ("x > 20 mm", x > 0.02)]
        print(
            "final map, mean |rotation| per mm pushed (model frame): "
            + ", ".join(f"{name}: {rot[sel].mean():.3f} deg/mm" for name, sel in parts if sel.any())
        )
    return 0


def _installed(package: str) -> bool:
    """Whether ``package`` is installed, without importing it: a module with a file (a directory
    of that name without ``__init__.py``, such as Ray's ``/tmp/ray``, is only a namespace)."""
    import importlib.util

    spec = importlib.util.find_spec(package)
    return spec is not None and spec.origin is not None


def _backend(args: argparse.Namespace) -> dict:
    """The evaluate() arguments of ``--ray [ADDRESS]`` and ``--workers``."""
    if args.ray is None:
        return {}
    return {"backend": "ray", "address": args.ray or None, "workers": args.workers}


def _sweep(args: argparse.Namespace) -> int:
    from pmet.evaluation.sweep import sweep

    t0 = time.perf_counter()
    paths = sweep(
        args.agents,
        args.scenarios,
        args.seeds,
        args.trials,
        args.iterations,
        args.max_pushes,
        args.action_mode,
        out=args.out,
        progress=not args.quiet,
        **(_backend(args) or {"backend": "local"}),
    )
    with open(os.path.join(args.out, "summary.md")) as f:
        print(f.read(), end="")
    print(
        f"wrote {len(paths)} results files and {os.path.join(args.out, 'summary.md')} "
        f"(wall time {time.perf_counter() - t0:.1f} s, not in the files)"
    )
    return 0


def _collect(args: argparse.Namespace) -> int:
    from pmet.scale.minari import collect

    t0 = time.perf_counter()
    ds = collect(
        args.dataset,
        args.agent,
        args.scenario,
        args.trials,
        args.iterations,
        args.seed,
        args.max_pushes,
        args.action_mode,
        reference_trials=args.reference_trials,
        author=args.author,
        progress=not args.quiet,
        data_format=args.data_format,
    )
    meta = ds.storage.metadata
    print(
        f"wrote Minari dataset {args.dataset}: {ds.total_episodes} episodes, {ds.total_steps} steps "
        f"({ds.storage.data_path}; wall time {time.perf_counter() - t0:.1f} s)"
    )
    if "ref_min_score" in meta:
        print(
            f"reference scores (mean return per iteration, seed {args.seed + 1}): random {meta['ref_min_score']:.2f}, "
            f"manipulation_map {meta['ref_max_score']:.2f}"
        )
    return 0


def _train_bc(args: argparse.Namespace) -> int:
    from pmet.learn.bc import train_bc

    out = args.out or "results/bc-" + "".join(c if c.isalnum() or c in "-_." else "_" for c in args.dataset)
    train_bc(
        args.dataset,
        out,
        args.epochs,
        args.seed,
        args.batch_size,
        args.learning_rate,
        threads=args.threads,
        progress=not args.quiet,
    )
    print(f"evaluate it with: pmet eval --agent sb3:{out} --seed SEED (a seed whose trials the dataset does not hold)")
    return 0


def _add_backend_options(p) -> None:
    p.add_argument(
        "--ray",
        nargs="?",
        const="",
        default=None,
        metavar="ADDRESS",
        help='run the trials as Ray tasks (needs pip install "pmet[ray]"): on the cluster at ADDRESS '
        "('auto', 'ray://HOST:10001'), or without one on a local cluster started for this run; the results "
        "file is the same bytes as without --ray (default: no Ray, trials one after the other here)",
    )
    p.add_argument(
        "--workers",
        type=_positive,
        default=None,
        help="CPUs of the local Ray cluster, i.e. trials at once (default: all cores; --ray without ADDRESS only)",
    )


def _compare(args: argparse.Namespace) -> int:
    from pmet.evaluation.compare import ladder_difference, paired_difference
    from pmet.evaluation.report import print_table
    from pmet.evaluation.runner import evaluate

    docs = []
    for agent in (args.a, args.b):
        r = evaluate(
            agent,
            args.scenario,
            args.trials,
            args.iterations,
            args.seed,
            args.max_pushes,
            args.action_mode,
            progress=not args.quiet,
        )
        print_table(r)
        docs.append(r)
    d = paired_difference(docs[0], docs[1], args.seed)
    lo, hi = d["ci95"]
    lanes = [f"{doc['agent']} is privileged (given the ground truth)" for doc in docs if doc.get("privileged")]
    if lanes:
        print("note: " + "; ".join(lanes) + ": it is ranked apart, not against the agents that see estimates only")
    print(
        f"paired difference of mean pushes to goal ({args.a} − {args.b}; a miss counts as the budget of "
        f"{args.max_pushes}) over {args.trials} trials: {d['mean_difference']:.2f} (95% CI {lo:.2f} to {hi:.2f})"
    )
    print(
        f"paired differences ({args.a} − {args.b}) on each tolerance, 95% CI over trials: the share of iterations "
        "reaching it, and the pushes to reach it:"
    )
    for rung in ladder_difference(docs[0], docs[1], args.seed):
        lo, hi = rung["ci95"]
        plo, phi = rung["pushes_ci95"]
        print(
            f"  {rung['tolerance_mm']:>3} mm: {rung['mean_difference']:+.0%} ({lo:+.0%} to {hi:+.0%}); "
            f"{rung['pushes_difference']:+.2f} pushes ({plo:+.2f} to {phi:+.2f})"
        )
    return 0


def _train_prior(args: argparse.Namespace) -> int:
    from pmet.learn.prior import train_prior, train_shape_prior

    t0 = time.perf_counter()
    if args.kind == "shape":
        scenarios = args.scenarios
        out = args.output or os.path.join("models", "prior-shape.json")
        prior = train_shape_prior(
            scenarios,
            args.trials or 20,
            args.iterations,
            args.seed,
            args.validation_trials or 5,
            progress=not args.quiet,
        )
        prior.save(out)
        m = prior.meta
        print(
            f"trained on {m['maps']} maps of {args.trials or 20} trials on each of {', '.join(scenarios)} "
            f"(harness seed {args.seed}); {m['samples']} entries kept; bandwidth {prior.bandwidth}, weight "
            f"{prior.weight} chosen on seed {args.seed + 1}"
        )
        print(f"wrote {out} ({time.perf_counter() - t0:.0f} s)")
        return 0
    out = args.output or os.path.join("models", f"prior-{os.path.splitext(os.path.basename(args.scenario))[0]}.json")
    prior = train_prior(
        args.scenario,
        args.trials or 80,
        args.iterations,
        args.seed,
        args.validation_trials or 20,
        args.bandwidth * 1e-3,
        progress=not args.quiet,
    )
    prior.save(out)
    m = prior.meta
    print(
        f"trained on {m['maps']} maps of {m['trials']} trials (harness seed {args.seed}); weight {prior.weight} "
        f"chosen on {m['validation_trials']} trials (seed {args.seed + 1}): pushes to goal "
        + ", ".join(f"{w}: {s:.2f}" for w, s in zip(m["weights"], m["validation_pushes_to_goal"]))
    )
    print(f"wrote {out} ({time.perf_counter() - t0:.0f} s)")
    return 0


def _serve(args: argparse.Namespace) -> int:
    cfg = {
        "host": args.host,
        "port": args.port,
        "token": args.token or None,
        "max_envs": args.max_envs,
        "idle_timeout_s": args.idle_timeout,
        "request_timeout_s": args.request_timeout,
        "body_limit_bytes": args.body_limit,
        "workers": args.workers,
        "log_requests": args.log,
        "withhold_truth": args.withhold_truth,
        "truth_log": args.truth_log,
    }
    try:
        pmet._core.serve(cfg)
    except KeyboardInterrupt:
        pass
    print("pmet serve: stopped", flush=True)
    return 0


def _budgets(text: str):
    """argparse type: comma-separated positive push budgets (empty: none)."""
    out = []
    for part in filter(None, (p.strip() for p in text.split(","))):
        out.append(_positive(part.replace("_", "")))
    return tuple(sorted(set(out)))


def _stages(text: str):
    """argparse type: comma-separated TOLERANCE_MM:PUSHES curriculum stages, as (m, pushes)."""
    out = []
    for part in filter(None, (p.strip() for p in text.split(","))):
        tol, sep, pushes = part.partition(":")
        if not sep:
            raise argparse.ArgumentTypeError(f"stage {part!r}: use TOLERANCE_MM:PUSHES, e.g. 5:40000")
        out.append((_millimetres(tol) * 1e-3, _positive(pushes.replace("_", ""))))
    if not out:
        raise argparse.ArgumentTypeError("need at least one stage")
    return out


def _millimetres(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive number of millimetres, got {text!r}") from None
    if not (np.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number of millimetres, got {text}")
    return v


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}") from None
    if not (np.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return v


def _rl(args: argparse.Namespace) -> int:
    from pmet import rl

    if args.cmd == "train":
        out = args.out or f"results/{args.algo.replace('-', '_')}-{args.scenario}-seed{args.seed}"
        pushes = args.pushes or (50_000 if args.algo == "ppo" else 25_000)
        rl.train(
            args.algo,
            args.scenario,
            pushes,
            args.seed,
            out,
            args.threads,
            args.num_envs,
            args.privileged,
            None if args.success_tolerance is None else args.success_tolerance * 1e-3,
            checkpoints=[c for c in args.checkpoints if c < pushes],
            init_from=args.init_from,
        )
        print(f"evaluate it with: pmet eval --agent sb3:{out} --scenario {args.scenario}")
        return 0
    if args.cmd == "train-curriculum":
        out = args.out or f"results/{args.algo.replace('-', '_')}-curriculum-{args.scenario}-seed{args.seed}"
        metas = rl.train_stages(args.algo, args.stages, args.scenario, args.seed, out, args.threads, args.num_envs)
        for k, m in enumerate(metas):
            print(
                f"stage {k + 1}: tolerance {m['success_tolerance']} m, {m['pushes_this_run']} pushes "
                f"({m['pushes_done']} in all), {m['wall_time_s']} s: {out}/stage-{k + 1}"
            )
        from pmet.plots import training_curves

        curves = {
            f"stage {k + 1}, {m['success_tolerance'] * 1e3:g} mm": os.path.join(out, f"stage-{k + 1}", "curve.csv")
            for k, m in enumerate(metas)
        }
        training_curves(curves, os.path.join(out, "curves.png"), window=200, tolerances=(1, 2, 5), log=False)
        print(f"wrote {out}/curves.png (episodes reaching 1, 2 and 5 mm against training pushes)")
        print(f"evaluate a stage with: pmet eval --agent sb3:{out}/stage-{len(metas)} --scenario {args.scenario}")
        return 0
    if args.cmd == "bench-train":
        from pmet.bench.train import main as bench_train

        bench_train(args.scenario, args.num_envs, args.pushes, args.chunk, args.seed, args.threads)
        return 0
    runs = rl.default_runs(
        args.ppo_budgets,
        args.her_algo,
        args.her_budgets,
        None if args.her_tolerance is None else args.her_tolerance * 1e-3,
        args.privileged_budgets,
    )
    rl.benchmark_learners(
        args.scenario,
        runs,
        args.seed,
        args.eval_seed,
        args.trials,
        args.iterations,
        args.out,
        args.docs or None,
        args.threads,
        args.num_envs,
        progress=not args.quiet,
        reuse_models=args.reuse_models,
        seeds=args.seeds,
    )
    return 0


def _add_rl_parsers(sub, fmt) -> None:
    t = sub.add_parser(
        "train", help='train PPO, SAC+HER or TQC+HER (needs pip install "pmet[rl]")', formatter_class=fmt
    )
    t.add_argument("algo", choices=["ppo", "sac-her", "tqc-her"], help="the learner")
    t.add_argument("--scenario", default="peanut", type=_scenario, help="a shipped scenario or a JSON file")
    t.add_argument(
        "--pushes",
        type=_positive,
        default=None,
        help="budget in env steps (default 50000 for ppo, 25000 for the HER learners)",
    )
    t.add_argument("--seed", type=_count, default=0, help="training seed (torch, numpy, the first trial)")
    t.add_argument("--out", default=None, help="output directory (default results/ALGO-SCENARIO-seedN)")
    t.add_argument("--threads", type=_positive, default=1, help="torch threads")
    t.add_argument(
        "--num-envs",
        type=_positive,
        default=1,
        help="envs stepped in parallel in Rust (1: one Gymnasium env in SB3's DummyVecEnv)",
    )
    t.add_argument("--privileged", action="store_true", help="add the true pose to the observation")
    t.add_argument(
        "--success-tolerance",
        type=_millimetres,
        default=None,
        help="training success tolerance, mm (default: the scenario's 1 mm)",
    )
    t.add_argument(
        "--checkpoints",
        type=_budgets,
        default=(),
        help="also save the model at these budgets, comma-separated (model-N.zip)",
    )
    t.add_argument(
        "--init-from",
        default=None,
        metavar="MODEL",
        help="continue the model of this training directory (same algo) for --pushes more, at this run's settings: "
        "a curriculum stage; a HER learner's buffer rewards are recomputed at the new tolerance",
    )
    tc = sub.add_parser(
        "train-curriculum",
        help="train one learner through stages of success tolerance (needs the rl extra)",
        formatter_class=fmt,
    )
    tc.add_argument("algo", choices=["ppo", "sac-her", "tqc-her"], help="the learner")
    tc.add_argument(
        "--stages",
        type=_stages,
        default="5:40000,2:30000,1:30000",
        help="comma-separated TOLERANCE_MM:PUSHES, trained in order, each stage saved to OUT/stage-K",
    )
    tc.add_argument("--scenario", default="peanut", type=_scenario, help="a shipped scenario or a JSON file")
    tc.add_argument("--seed", type=_count, default=0, help="training seed")
    tc.add_argument("--num-envs", type=_positive, default=8, help="training envs stepped in parallel in Rust")
    tc.add_argument("--threads", type=_positive, default=1, help="torch threads")
    tc.add_argument("--out", default=None, help="output directory (default results/ALGO-curriculum-SCENARIO-seedN)")
    bt = sub.add_parser(
        "bench-train", help="PPO training pushes/s: one env against the native vector env", formatter_class=fmt
    )
    bt.add_argument("--scenario", default="peanut", type=_scenario, help="a shipped scenario or a JSON file")
    bt.add_argument("--num-envs", type=_positive, default=8, help="envs of the vector side")
    bt.add_argument("--pushes", type=_positive, default=16_384, help="training pushes per side")
    bt.add_argument("--chunk", type=_positive, default=4096, help="pushes per alternating chunk")
    bt.add_argument("--seed", type=_count, default=0, help="training seed")
    bt.add_argument("--threads", type=_positive, default=1, help="torch threads")
    b = sub.add_parser(
        "benchmark-learners",
        formatter_class=fmt,
        help="train the learners at their budgets, evaluate them, random and the baseline on the ladder",
    )
    b.add_argument("--scenario", default="peanut", type=_scenario, help="a shipped scenario or a JSON file")
    b.add_argument(
        "--ppo-budgets",
        type=_budgets,
        default=(50_000, 200_000, 1_000_000),
        help="PPO budgets, comma-separated: one run of the largest, checkpoints at the others ('' none)",
    )
    b.add_argument("--her-algo", choices=["tqc-her", "sac-her"], default="tqc-her", help="the HER learner")
    b.add_argument(
        "--her-budgets", type=_budgets, default=(50_000, 100_000), help="HER learner budgets, comma-separated ('' none)"
    )
    b.add_argument(
        "--her-tolerance",
        type=_millimetres,
        default=5.0,
        help="the HER learner's training success tolerance (and goal reward), mm",
    )
    b.add_argument(
        "--privileged-budgets",
        type=_budgets,
        default=(200_000,),
        help="budgets of PPO with the privileged observation (true pose), comma-separated ('' none)",
    )
    b.add_argument("--num-envs", type=_positive, default=8, help="training envs stepped in parallel in Rust")
    b.add_argument("--seed", type=_count, default=0, help="training seed")
    b.add_argument(
        "--seeds",
        type=_comma_list(_count, "training seed"),
        default=None,
        help="several training seeds, comma-separated: every run trained with each, the table the mean over them "
        "with their range and the per-seed figures (default: --seed alone)",
    )
    b.add_argument("--eval-seed", type=_seed, default=0, help="evaluation seed (trial t: seed*10007 + t)")
    b.add_argument("--trials", type=_positive, default=10, help="evaluation trials")
    b.add_argument("--iterations", type=_positive, default=10, help="evaluation iterations per trial")
    b.add_argument("--out", default="results/learners", help="where models and evaluation files go")
    b.add_argument("--docs", default="docs", help="where the summary JSON and plots go ('' for none)")
    b.add_argument("--threads", type=_positive, default=1, help="torch threads")
    b.add_argument("--quiet", action="store_true", help="no progress bar")
    b.add_argument(
        "--reuse-models",
        action="store_true",
        help="evaluate the models already trained in --out (same settings and seed) instead of retraining",
    )


def main(argv=None) -> int:
    fmt = argparse.ArgumentDefaultsHelpFormatter
    ap = argparse.ArgumentParser(prog="pmet", description="PMET pushing-table simulator", formatter_class=fmt)
    sub = ap.add_subparsers(dest="cmd", required=True)
    agent_help = (
        "manipulation_map, manipulation_map_lookahead, random, map_prior:PATH or map_prior_lookahead:PATH "
        "(a pmet train-prior file), sb3:PATH (a pmet train directory), module:factory (from the current "
        "directory) or path/to/file.py:factory; a factory is called as factory(ctx) per trial, ctx a "
        "pmet.agents.AgentContext, and returns a Policy"
    )
    for name, help_ in [("eval", "evaluate an agent in the paper's protocol"), ("compare", "compare two agents")]:
        e = sub.add_parser(name, help=help_, description=help_, formatter_class=fmt)
        if name == "eval":
            e.add_argument("--agent", default="manipulation_map", help=f"the agent: {agent_help}")
            e.add_argument(
                "--output",
                default=None,
                help="results JSON (default: results/eval-AGENT-SCENARIO-TRIALSxITERATIONS-seedSEED.json)",
            )
            e.add_argument("--plot", default=None, help="also write the learning curve and ladder to this PNG")
            e.add_argument(
                "--map-plot",
                default=None,
                help="also write the final manipulation map as T glyphs to this PNG (map agents)",
            )
        else:
            e.add_argument("a", help=f"the first agent: {agent_help}")
            e.add_argument("b", help="the second agent, the same forms (the difference is a − b)")
        e.add_argument(
            "--scenario",
            default="peanut",
            type=_scenario,
            help="a shipped scenario (pmet scenarios) or a scenario JSON file",
        )
        e.add_argument("--trials", type=_positive, default=10, help="trials: fresh tables, start poses and models")
        e.add_argument("--iterations", type=_positive, default=10, help="iterations (goals) per trial")
        e.add_argument("--seed", type=_seed, default=0, help="evaluation seed; trial t uses seed*10007 + t")
        e.add_argument("--max-pushes", type=_positive, default=50, help="pushes before an iteration is truncated")
        e.add_argument(
            "--action-mode", default="continuous", choices=["continuous", "discrete"], help="the env's action mode"
        )
        e.add_argument("--quiet", action="store_true", help="no progress bar")
        if name == "eval":
            _add_backend_options(e)
    sw = sub.add_parser(
        "sweep",
        help="evaluate agents × scenarios × seeds (with --ray: every trial in one Ray submission)",
        description="evaluate every agent on every scenario with every seed; one results file per run (the "
        "file pmet eval writes for the same arguments) and a summary table, OUT/summary.md",
        formatter_class=fmt,
    )
    sw.add_argument(
        "--agents",
        type=_comma_list(str, "agent"),
        default="manipulation_map,random",
        help=f"comma-separated agents, each {agent_help}",
    )
    sw.add_argument(
        "--scenarios",
        type=_comma_list(_scenario, "scenario"),
        default="peanut",
        help="comma-separated shipped scenarios or scenario JSON files",
    )
    sw.add_argument(
        "--seeds",
        type=_comma_list(_seed, "seed"),
        default="0",
        help="comma-separated evaluation seeds; trial t uses seed*10007 + t",
    )
    sw.add_argument("--trials", type=_positive, default=10, help="trials per run")
    sw.add_argument("--iterations", type=_positive, default=10, help="iterations (goals) per trial")
    sw.add_argument("--max-pushes", type=_positive, default=50, help="pushes before an iteration is truncated")
    sw.add_argument(
        "--action-mode", default="continuous", choices=["continuous", "discrete"], help="the env's action mode"
    )
    sw.add_argument("--out", default="results/sweep", help="directory of the results files and summary.md")
    sw.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_backend_options(sw)
    bsw = sub.add_parser(
        "bench-sweep",
        help="a sweep on 1 Ray worker against 2, side by side, and Ray's cost per task (needs pmet[ray])",
        formatter_class=fmt,
    )
    bsw.add_argument(
        "--agents", type=_comma_list(str, "agent"), default="manipulation_map,random", help="the sweep's agents"
    )
    bsw.add_argument(
        "--scenarios", type=_comma_list(_scenario, "scenario"), default="peanut,kidney", help="its scenarios"
    )
    bsw.add_argument("--seeds", type=_comma_list(_seed, "seed"), default="0,1", help="its evaluation seeds")
    bsw.add_argument("--trials", type=_positive, default=10, help="trials per run")
    bsw.add_argument("--iterations", type=_positive, default=10, help="iterations per trial")
    bsw.add_argument("--rounds", type=_positive, default=2, help="rounds of both sides, the order reversing")
    bsw.add_argument("--tasks", type=_positive, default=2000, help="no-op tasks of the per-task cost")
    co = sub.add_parser(
        "collect",
        help='record an agent\'s evaluation trials as a Minari dataset (needs pip install "pmet[minari]")',
        description="record trials x iterations of an agent in the evaluation protocol (the same trial seeds) as "
        "a Minari dataset, one episode per iteration, with reference scores of random and the map",
        formatter_class=fmt,
    )
    co.add_argument("--dataset", required=True, help="the new dataset's Minari ID, (namespace/)name-vN")
    co.add_argument("--agent", default="manipulation_map", help=f"the agent: {agent_help}")
    co.add_argument("--scenario", default="peanut", type=_scenario, help="a shipped scenario or a JSON file")
    co.add_argument("--trials", type=_positive, default=10, help="trials recorded")
    co.add_argument("--iterations", type=_positive, default=10, help="iterations (episodes) per trial")
    co.add_argument("--seed", type=_seed, default=0, help="trial t uses seed*10007 + t")
    co.add_argument("--max-pushes", type=_positive, default=50, help="pushes before an iteration is truncated")
    co.add_argument(
        "--action-mode", default="continuous", choices=["continuous", "discrete"], help="the env's action mode"
    )
    co.add_argument(
        "--reference-trials",
        type=_count,
        default=10,
        help="trials of random and of the map, at seed SEED+1, for the reference scores (0: none)",
    )
    co.add_argument("--author", default=None, help="the dataset's author, in its metadata")
    co.add_argument(
        "--data-format",
        choices=["hdf5", "arrow"],
        default="hdf5",
        help="Minari's storage: HDF5 (Minari's default) or Apache Arrow (a few times smaller)",
    )
    co.add_argument("--quiet", action="store_true", help="no progress bar")
    bc = sub.add_parser(
        "train-bc",
        help="behaviour cloning from a Minari dataset of pmet collect (needs the minari and rl extras)",
        formatter_class=fmt,
    )
    bc.add_argument("--dataset", required=True, help="a Minari dataset ID written by pmet collect")
    bc.add_argument("--out", default=None, help="output directory (default results/bc-DATASET)")
    bc.add_argument("--epochs", type=_positive, default=200, help="passes over the training transitions")
    bc.add_argument("--seed", type=_count, default=0, help="torch, numpy and the held-out trials")
    bc.add_argument("--batch-size", type=_positive, default=256, help="transitions per gradient step")
    bc.add_argument("--learning-rate", type=_positive_float, default=1e-3, help="Adam's step size")
    bc.add_argument("--threads", type=_positive, default=1, help="torch threads")
    bc.add_argument("--quiet", action="store_true", help="no progress bar")
    d = sub.add_parser("demo", help="a demonstration series of pushes", formatter_class=fmt)
    d.add_argument("--scenario", default="peanut", type=_scenario, help="a shipped scenario or a JSON file")
    d.add_argument("--seed", type=_seed, default=0, help="table seed")
    d.add_argument("--pushes", type=_positive, default=10, help="number of pushes")
    d.add_argument("--output", default=None, help="write the pushes as JSON to this file")
    b = sub.add_parser(
        "bench",
        help="physics cost, small-push overshoot, the tick check, env and vector-env throughput",
        formatter_class=fmt,
    )
    b.add_argument("--scenario", default="peanut", type=_scenario, help="a shipped scenario or a JSON file")
    b.add_argument("--repeats", type=_positive, default=20, help="20 mm pushes timed")
    b.add_argument("--steps", type=_positive, default=500, help="env steps of the single-env throughput run")
    b.add_argument(
        "--memory-steps",
        type=int,
        default=0,
        help="also step a 32-env vector env this many steps, printing its RSS (e.g. 100000)",
    )
    b.add_argument(
        "--ratio-seeds",
        type=_count,
        default=3,
        help="repeat the gym-pusht comparison with this many more action seeds (0: none)",
    )
    pe = sub.add_parser("perception", help="shape and localization accuracy and cost", formatter_class=fmt)
    pe.add_argument("--seeds", type=_positive, default=20, help="acquisitions per scenario")
    pe.add_argument("--poses", type=_positive, default=200, help="localizations per scenario")
    sv = sub.add_parser(
        "serve", help="run the HTTP/JSON environment server (gym-http-api v1 compatible)", formatter_class=fmt
    )
    sv.add_argument("--host", default="127.0.0.1", help="bind address (default loopback; others need --token)")
    sv.add_argument("--port", type=int, default=5000, help="TCP port (0: a free one; the address is printed)")
    sv.add_argument(
        "--token",
        default=os.environ.get("PMET_TOKEN"),
        help="bearer token required of every request (default: $PMET_TOKEN)",
    )
    sv.add_argument("--max-envs", type=int, default=64, help="live instance limit")
    sv.add_argument("--idle-timeout", type=float, default=600.0, help="close instances idle this long, s")
    sv.add_argument("--request-timeout", type=float, default=60.0, help="per-request time limit, s")
    sv.add_argument("--body-limit", type=int, default=1 << 20, help="request body limit, bytes")
    sv.add_argument("--workers", type=int, default=0, help="env computations at once (0: the number of cores)")
    sv.add_argument("--log", action="store_true", help="log every request to stderr")
    sv.add_argument(
        "--withhold-truth",
        action="store_true",
        help="keep the ground truth from the clients: no ground-truth key in any reply's info, privileged envs "
        "and rendering refused (403), the truth appended to --truth-log for whoever runs the server",
    )
    sv.add_argument(
        "--truth-log",
        default="pmet-truth.jsonl",
        help="the JSON-lines file the withheld truth goes to, one line per reset and step (--withhold-truth only)",
    )
    bs = sub.add_parser(
        "bench-server", help="load benchmark of the server against in-process stepping", formatter_class=fmt
    )
    bs.add_argument("--clients", type=_positive, default=32, help="concurrent client threads")
    bs.add_argument("--steps", type=_positive, default=200, help="steps per client")
    bs.add_argument("--seed", type=_seed, default=0, help="first env seed")
    bs.add_argument("--url", default=None, help="an already running server (default: start one)")
    tp = sub.add_parser(
        "train-prior",
        help="learn a manipulation-map prior across trials (the map_prior agents)",
        description="Run the paper's agent on training trials, fit a map prior over outline positions in "
        "frame C to their final maps, choose its weight on validation trials (harness seed SEED + 1) and "
        "save it. Evaluate it with --agent map_prior:OUTPUT on other seeds.",
        formatter_class=fmt,
    )
    tp.add_argument(
        "--kind",
        default="outline",
        choices=["outline", "shape"],
        help="outline: over outline position, for one table (--scenario); shape: over push-point geometry, "
        "for any object, trained on several tables (--scenarios)",
    )
    tp.add_argument("--scenario", default="peanut", type=_scenario, help="the table of an outline prior")
    tp.add_argument(
        "--scenarios",
        default="peanut,ellipse,peanut-sticky-small,peanut-sticky-large",
        type=_scenario_list,
        help="comma-separated tables of a shape prior",
    )
    tp.add_argument("--trials", type=_positive, default=None, help="training trials (per table); default 80 / 20")
    tp.add_argument("--iterations", type=_positive, default=10, help="iterations (goals) per trial")
    tp.add_argument(
        "--validation-trials",
        type=_positive,
        default=None,
        help="trials (per table) that choose the weight; default 20 / 5",
    )
    tp.add_argument("--seed", type=_seed, default=1000, help="harness seed of the training trials")
    tp.add_argument("--bandwidth", type=_millimetres, default=5.0, help="kernel width along the outline, mm")
    tp.add_argument(
        "--output", default=None, help="the prior JSON (default: models/prior-SCENARIO.json, prior-shape.json)"
    )
    tp.add_argument("--quiet", action="store_true", help="no progress bar")
    ba = sub.add_parser(
        "benchmark-agents",
        help="train the priors and compare every map agent with the greedy map on four tables",
        formatter_class=fmt,
    )
    ba.add_argument(
        "--scenarios",
        default="peanut,kidney,peanut-sticky-small,peanut-sticky-large",
        type=_scenario_list,
        help="comma-separated scenarios",
    )
    ba.add_argument("--seeds", default="0,1", help="comma-separated evaluation seeds")
    ba.add_argument(
        "--validation-seed",
        type=_seed,
        default=1001,
        help="the harness seed on which the lookahead's score and depth are chosen (never an evaluation seed)",
    )
    ba.add_argument("--trials", type=_positive, default=30, help="evaluation (and validation) trials per seed")
    ba.add_argument("--iterations", type=_positive, default=10, help="iterations per trial")
    ba.add_argument("--out", default="docs", help="where the JSON summary and the plot go")
    ba.add_argument("--models", default="models", help="where the priors are saved (reused when present)")
    _add_rl_parsers(sub, fmt)
    sub.add_parser("scenarios", help="list the shipped scenarios", formatter_class=fmt)
    s = sub.add_parser("scenario", help="print a scenario with every default written out", formatter_class=fmt)
    s.add_argument("name", type=_scenario, help="a shipped scenario or a JSON file")
    args = ap.parse_args(argv)
    # an agent that cannot be loaded is a usage error: one line, exit 2, before any work or file
    from pmet.agents.registry import AgentSpecError, resolve_agent

    specs = {
        "eval": lambda: [args.agent],
        "compare": lambda: [args.a, args.b],
        "sweep": lambda: args.agents,
        "collect": lambda: [args.agent],
        "bench-sweep": lambda: args.agents,
    }
    try:
        for spec in specs.get(args.cmd, list)():
            resolve_agent(spec)  # imported once here; evaluate finds it loaded
    except AgentSpecError as e:
        ap.exit(2, f"{ap.prog} {args.cmd}: error: {e}\n")
    if args.cmd in ("eval", "sweep") and args.workers is not None and (args.ray is None or args.ray):
        ap.exit(2, f"{ap.prog} {args.cmd}: error: argument --workers: applies to --ray without an ADDRESS only\n")
    if (getattr(args, "ray", None) is not None or args.cmd == "bench-sweep") and not _installed("ray"):
        ap.exit(2, f'{ap.prog} {args.cmd}: error: argument --ray: Ray is not installed: pip install "pmet[ray]"\n')
    if args.cmd in ("collect", "train-bc") and not _installed("minari"):
        ap.exit(2, f'{ap.prog} {args.cmd}: error: Minari is not installed: pip install "pmet[minari]"\n')
    try:
        if args.cmd == "demo":
            return _demo(args)
        if args.cmd == "eval":
            return _eval(args)
        if args.cmd == "compare":
            return _compare(args)
        if args.cmd == "sweep":
            return _sweep(args)
        if args.cmd == "collect":
            return _collect(args)
        if args.cmd == "bench-sweep":
            from pmet.bench.scaleout import main as bench_sweep

            bench_sweep(args.agents, args.scenarios, args.seeds, args.trials, args.iterations, args.rounds, args.tasks)
            return 0
        if args.cmd == "train-bc":
            return _train_bc(args)
        if args.cmd in ("train", "train-curriculum", "bench-train", "benchmark-learners"):
            return _rl(args)
        if args.cmd == "bench":
            return _bench(args)
        if args.cmd == "train-prior":
            return _train_prior(args)
        if args.cmd == "benchmark-agents":
            from pmet.bench.agents import main as agents_main

            return agents_main(args)
        if args.cmd == "perception":
            from pmet.bench.perception import main as perception_main

            return perception_main(args.seeds, args.poses)
        if args.cmd == "serve":
            return _serve(args)
        if args.cmd == "bench-server":
            from pmet.bench.server import main as bench_server_main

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
