"""``pmet compare-results A.json ... [--minus B.json ...]``: what existing results files say,
run again by no one: one agent's results over its training seeds pooled per trial, by
iteration, the change within a trial, and the paired difference from another group, each with
a bootstrap 95% CI over trials (:func:`pmet.evaluation.compare.results_comparison`)."""

from __future__ import annotations

import argparse

HELP = "pool results files and pair them with others, with CIs over trials (nothing is run)"
DESCRIPTION = (
    "Pool the results files of one agent (its training seeds, say) per trial, and compare them with another "
    "group on the same trial seeds: pushes to goal, by iteration, and with --early/--late the change within "
    "a trial (late minus early), each with a bootstrap 95% CI over trials."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("results", nargs="+", help="results JSON files (pmet eval) of group a, on the same trial seeds")
    p.add_argument("--minus", nargs="+", default=[], metavar="RESULTS", help="group b: the difference is a − b")
    p.add_argument("--early", default="", help="the first iterations of a trial, FIRST-LAST (1-based), e.g. 1-3")
    p.add_argument("--late", default="", help="the last iterations of a trial, FIRST-LAST, e.g. 8-10")
    p.add_argument("--seed", type=int, default=0, help="the bootstrap's seed; default 0")
    p.add_argument("--json", default=None, help="also write the figures as JSON here")


def _line(name: str, s: dict, sign: str) -> str:
    lo, hi = s["ci95"]
    return f"  {name}: {s['mean']:{sign}.2f} (95% CI {lo:{sign}.2f} to {hi:{sign}.2f})"


def _print(title: str, g: dict, sign: str = "") -> None:
    print(title)
    for key, name in (("pushes_to_goal", "pushes to goal"), ("early", "early"), ("late", "late")):
        if key in g:
            print(_line(name, g[key], sign))
    if "late_minus_early" in g:
        print(_line("late − early", g["late_minus_early"], "+"))
    print("  by iteration: " + " ".join(f"{v:.2f}" for v in g["by_iteration"]))


def _load(paths, name: str):
    import json

    from pmet.cli._args import UsageError

    docs = []
    for path in paths:
        try:
            with open(path) as f:
                docs.append(json.load(f))
        except (OSError, ValueError) as e:
            raise UsageError(f"invalid argument `{name}` = {path!r}: {e}") from None
    return docs


def prepare(args: argparse.Namespace) -> None:
    args.docs_a, args.docs_b = _load(args.results, "results"), _load(args.minus, "minus")


def run(args: argparse.Namespace) -> int:
    import json

    from pmet.evaluation.compare import results_comparison

    out = results_comparison(args.docs_a, args.docs_b, args.early, args.late, args.seed)
    print(f"{out['trials']} trials; a: {len(args.results)} results" + (f", b: {len(args.minus)}" if args.minus else ""))
    _print("a", out["a"])
    if args.minus:
        _print("b", out["b"])
        _print("a − b, paired by trial", out["a_minus_b"], "+")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0
