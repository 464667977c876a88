"""``pmet train-prior``: learn a manipulation-map prior across trials (the ``map_prior``
agents): an outline prior for one table, or a shape prior over push-point geometry trained on
several tables (:mod:`pmet.learn.prior`)."""

from __future__ import annotations

import argparse

from pmet.cli._args import comma_list, millimetres, positive, positive_float, scenario, scenario_list, seed

_SCENARIOS_DEFAULT = "peanut,ellipse,peanut-sticky-small,peanut-sticky-large"

HELP = "learn a manipulation-map prior across trials (the map_prior agents)"
DESCRIPTION = (
    "Run the paper's agent on training trials, fit a map prior over outline positions in "
    "frame C to their final maps, choose its weight on validation trials (harness seed SEED + 1) and "
    "save it. Evaluate it with --agent map_prior:OUTPUT on other seeds."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--kind",
        default="outline",
        choices=["outline", "shape", "forward"],
        help="outline: over outline position, for one table (--scenario); shape: over push-point geometry, "
        "for any object, trained on several tables (--scenarios); forward: a learned forward model of a push "
        "(a perceptron, needs the rl extra), trained on single pushes of --scenarios",
    )
    p.add_argument("--scenario", default="peanut", type=scenario, help="the table of an outline prior")
    p.add_argument(
        "--scenarios",
        default=None,
        type=scenario_list,
        help=f"comma-separated tables of a shape prior (default {_SCENARIOS_DEFAULT}) or of a forward model "
        "(default suite:train)",
    )
    p.add_argument("--trials", type=positive, default=None, help="training trials (per table); default 80 / 20")
    p.add_argument("--iterations", type=positive, default=10, help="iterations (goals) per trial")
    p.add_argument(
        "--validation-trials", type=positive, default=None, help="trials per table choosing the weight; 20 / 5"
    )
    p.add_argument(
        "--validation-scenarios",
        default=None,
        type=scenario_list,
        help="shape prior: choose its bandwidth and weight on these tables (e.g. suite:validation, its first "
        "--validation-trials tables) instead of other trials of --scenarios",
    )
    p.add_argument(
        "--weights",
        default=None,
        type=comma_list(positive_float, "positive number"),
        help="shape prior: the weights chosen among (default 0.3,1,2,5)",
    )
    p.add_argument(
        "--bandwidths",
        default=None,
        type=comma_list(positive_float, "positive number"),
        help="shape prior: the kernel bandwidths chosen among, in units of the scaled features (default 0.25,0.5)",
    )
    p.add_argument(
        "--hidden",
        default="64,64",
        type=comma_list(positive, "positive int"),
        help="forward model: its hidden layers' widths",
    )
    p.add_argument("--steps", type=positive, default=2000, help="forward model: full-batch Adam steps")
    p.add_argument(
        "--explore",
        type=float,
        default=0.3,
        help="forward model: the fraction of training pushes made at a random point and length",
    )
    p.add_argument("--seed", type=seed, default=1000, help="harness seed of the training trials")
    p.add_argument("--bandwidth", type=millimetres, default=5.0, help="kernel width along the outline, mm")
    p.add_argument(
        "--output", default=None, help="the prior JSON (default: models/prior-SCENARIO.json, prior-shape.json)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    import time

    t0 = time.perf_counter()
    out = {"shape": _shape, "forward": _forward}.get(args.kind, _outline)(args)
    print(f"wrote {out} ({time.perf_counter() - t0:.0f} s)")
    return 0


def _shape(args: argparse.Namespace) -> str:
    """Train and save a shape prior; returns its path."""
    import os

    from pmet.learn.prior import train_shape_prior

    scenarios = args.scenarios or scenario_list(_SCENARIOS_DEFAULT)
    out = args.output or os.path.join("models", "prior-shape.json")
    prior = train_shape_prior(
        scenarios,
        args.trials or 20,
        args.iterations,
        args.seed,
        args.validation_trials or 5,
        progress=not args.quiet,
        validation_scenarios=args.validation_scenarios,
        **{k: tuple(v) for k, v in (("weights", args.weights), ("bandwidths", args.bandwidths)) if v},
    )
    m = _save(prior, out)
    print(
        f"trained on {m['maps']} maps of {args.trials or 20} trials on each of {', '.join(scenarios)} "
        f"(harness seed {args.seed}); {m['samples']} entries kept; bandwidth {prior.bandwidth}, weight "
        f"{prior.weight} chosen on {', '.join(m['validation_scenarios'])} (seed {args.seed + 1})"
    )
    return out


def _forward(args: argparse.Namespace) -> str:
    """Train and save a forward-model prior; returns its path."""
    import os

    from pmet.learn.forward import train_forward_prior

    scenarios = args.scenarios or ["suite:train"]
    out = args.output or os.path.join("models", "prior-forward.json")
    prior = train_forward_prior(
        scenarios,
        args.trials or 200,
        args.iterations,
        args.seed,
        args.validation_scenarios or ["suite:validation"],
        args.validation_trials or 50,
        tuple(args.weights or (5.0, 10.0, 20.0)),
        tuple(args.hidden),
        args.steps,
        args.explore,
        progress=not args.quiet,
    )
    m = _save(prior, out)
    print(
        f"trained on {m['samples']} pushes of {m['trials']} trials on each of {', '.join(scenarios)} "
        f"(harness seed {args.seed}); weight {prior.weight} chosen on {', '.join(m['validation_scenarios'])} "
        f"(seed {args.seed + 1}): pushes to goal "
        + ", ".join(f"{s['weight']}: {s['pushes_to_goal']:.2f}" for s in m["validation"])
    )
    return out


def _outline(args: argparse.Namespace) -> str:
    """Train and save an outline prior for ``args.scenario``; returns its path."""
    import os

    from pmet.learn.prior import train_prior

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
    m = _save(prior, out)
    print(
        f"trained on {m['maps']} maps of {m['trials']} trials (harness seed {args.seed}); weight {prior.weight} "
        f"chosen on {m['validation_trials']} trials (seed {args.seed + 1}): pushes to goal "
        + ", ".join(f"{w}: {s:.2f}" for w, s in zip(m["weights"], m["validation_pushes_to_goal"]))
    )
    return out


def _save(prior, out: str):
    """Save ``prior`` at ``out``; returns its training record."""
    prior.save(out)
    return prior.meta
