"""``pmet benchmark-agents``: the map agents beyond the paper against the paper's greedy map, in
the same protocol, on four tables and several evaluation seeds.

For every scenario it trains (or reuses) a map prior with :func:`pmet.prior.train_prior` on its
own harness seeds (1000 and 1001, disjoint from the evaluation's), evaluates the greedy map, the
lookahead, the prior-started map and the prior-started lookahead with
:func:`pmet.evaluate.evaluate` on each evaluation seed, and reports each agent's paired
difference from the greedy map (same trial seeds: same tables, start poses and goals) in
pushes per iteration and on the tolerance ladder. On a table whose object the shape prior
(trained on ``peanut``, ``ellipse`` and the sticky peanut tables) never saw, ``kidney`` by
default, it also evaluates the shape-prior agents: the transfer test. It writes ``agents.json`` (every figure),
``agents_curves.png`` (pushes per iteration, all agents) and prints a Markdown table.
"""

from __future__ import annotations

import json
import os
import time
from typing import Any, Dict, List

import numpy as np

__all__ = ["AGENTS", "main"]

AGENTS = (
    ("map (paper, greedy)", "manipulation_map"),
    ("map + lookahead", "manipulation_map_lookahead"),
    ("map prior", "map_prior:{prior}"),
    ("map prior + lookahead", "map_prior_lookahead:{prior}"),
)
"""(label, agent spec) of the agents compared; ``{prior}`` is the scenario's prior file."""

SHAPE_AGENTS = (
    ("shape prior (object unseen)", "map_prior:{shape}"),
    ("shape prior + lookahead (object unseen)", "map_prior_lookahead:{shape}"),
)
"""The agents of the transfer test, on every table whose object the shape prior never saw."""


def _decision_ms(spec: str, scenario: str, seed: int, pushes: int = 200) -> float:
    """Mean wall time of one decision (``act``) of an agent over its first pushes, ms."""
    import gymnasium as gym

    from pmet.evaluate import make_agent

    env = gym.make("PMETPush-v0", scenario=scenario)
    pol = make_agent(spec, env, seed)
    obs, info = env.reset(seed=seed)
    pol.reset_trial(info)
    spent, n = 0.0, 0
    while n < pushes:
        t = time.perf_counter()
        action = pol.act(obs, info)
        spent += time.perf_counter() - t
        obs, reward, terminated, truncated, info = env.step(action)
        pol.observe(obs, reward, terminated, info)
        n += 1
        if terminated or truncated:
            obs, info = env.reset()
            if "model" in info:
                pol.reset_trial(info)
    env.close()
    return spent / n * 1e3


def _check_defaults(path: str, meta: Dict[str, Any], keys, trainer) -> None:
    """A reused prior must have been trained with the trainer's defaults, the ones the report
    describes (a prior a user trained otherwise at the same path would pass for them)."""
    import inspect

    from pmet.errors import InvalidArgumentError

    defaults = {k: p.default for k, p in inspect.signature(trainer).parameters.items()}
    odd = {k: meta.get(k) for k in keys if k in defaults and meta.get(k) != defaults[k]}
    if odd:
        raise InvalidArgumentError(
            f"the prior {path} was not trained with {trainer.__name__}'s defaults ({odd}): move it away "
            "or use --models with another directory"
        )


def main(args) -> int:
    from pmet.evaluate import evaluate, ladder_difference, paired_difference
    from pmet.plots import agent_curves
    from pmet.prior import MapPrior, load_prior, train_prior, train_shape_prior

    scenarios = list(args.scenarios)
    from pmet.errors import InvalidArgumentError

    try:
        seeds = [int(s) for s in str(args.seeds).split(",") if s.strip()]
    except ValueError:
        raise InvalidArgumentError(f"invalid argument `seeds` = {args.seeds!r}: comma-separated integers") from None
    if not seeds or min(seeds) < 0:
        raise InvalidArgumentError(f"invalid argument `seeds` = {args.seeds!r}: at least one seed, each >= 0")
    os.makedirs(args.out, exist_ok=True)
    os.makedirs(args.models, exist_ok=True)
    report: Dict[str, Any] = {"trials": args.trials, "iterations": args.iterations, "seeds": seeds, "scenarios": {}}
    shape_path = os.path.join(args.models, "prior-shape.json")
    t0 = time.perf_counter()
    if os.path.exists(shape_path):
        shape = load_prior(shape_path)
        _check_defaults(
            shape_path, shape.meta, ("seed", "trials", "iterations", "validation_trials"), train_shape_prior
        )
        report["shape_train_seconds"] = None
    else:
        shape = train_shape_prior(progress=False)
        shape.save(shape_path)
        report["shape_train_seconds"] = round(time.perf_counter() - t0, 1)
    report["shape_prior_meta"] = shape.meta
    unseen_shape = {"peanut-sticky-small": "peanut", "peanut-sticky-large": "peanut"}
    for sc in scenarios:
        path = os.path.join(args.models, f"prior-{os.path.splitext(os.path.basename(sc))[0]}.json")
        t0 = time.perf_counter()
        if os.path.exists(path):
            prior = MapPrior.load(path)
            _check_defaults(path, prior.meta, ("seed", "trials", "iterations", "validation_trials"), train_prior)
            train_s = None
        else:
            prior = train_prior(sc, progress=False)
            prior.save(path)
            train_s = time.perf_counter() - t0
        entry: Dict[str, Any] = {
            "prior": path,
            "prior_weight": prior.weight,
            "prior_meta": prior.meta,
            "train_seconds": train_s,
            "agents": {},
        }
        # the shape prior's object test: tables whose object (not only whose table) it never saw
        seen = {unseen_shape.get(s, s) for s in shape.scenarios}
        extra = SHAPE_AGENTS if unseen_shape.get(sc, sc) not in seen else ()
        for label, spec in AGENTS + extra:
            spec = spec.format(prior=path, shape=shape_path)
            per_seed = []
            for seed in seeds:
                doc = evaluate(spec, sc, args.trials, args.iterations, seed, progress=False)
                base = (
                    doc if spec == "manipulation_map" else entry["agents"]["map (paper, greedy)"]["docs"][len(per_seed)]
                )
                per_seed.append(doc)
                if doc is not base:
                    d = paired_difference(doc, base, seed)
                    lad = ladder_difference(doc, base, seed)
                else:
                    d, lad = None, None
                s = doc["summary"]
                print(
                    f"{sc:20} seed {seed} {label:24} {s['mean_pushes']:.2f} pushes "
                    + (
                        ""
                        if d is None
                        else f"({d['mean_difference']:+.2f} vs greedy, CI {d['ci95'][0]:+.2f}..{d['ci95'][1]:+.2f})"
                    ),
                    flush=True,
                )
                doc["_paired"] = {"pushes": d, "ladder": lad}
            entry["agents"][label] = {"spec": spec, "docs": per_seed}
        report["scenarios"][sc] = entry
    # decision time of each planner on peanut, measured in the env (wall clock, this machine)
    decision = {}
    sc0 = scenarios[0]
    for label, spec in AGENTS:
        decision[label] = round(
            _decision_ms(spec.format(prior=os.path.join(args.models, f"prior-{sc0}.json")), sc0, 0), 3
        )
    out = _compact(report, decision)
    with open(os.path.join(args.out, "agents.json"), "w") as f:
        json.dump(out, f, indent=1, sort_keys=True)
        f.write("\n")
    agent_curves(
        {sc: {label: a["docs"][0] for label, a in e["agents"].items()} for sc, e in report["scenarios"].items()},
        os.path.join(args.out, "agents_curves.png"),
    )
    print(markdown(out))
    print(f"wrote {os.path.join(args.out, 'agents.json')} and {os.path.join(args.out, 'agents_curves.png')}")
    return 0


def _compact(report: Dict[str, Any], decision: Dict[str, float]) -> Dict[str, Any]:
    """The report without the per-iteration runs: per scenario, agent and seed the summary
    figures and the paired differences from the greedy map."""
    out: Dict[str, Any] = {
        k: report[k] for k in ("trials", "iterations", "seeds", "shape_train_seconds", "shape_prior_meta")
    }
    out["decision_ms_peanut"] = decision
    out["scenarios"] = {}
    for sc, e in report["scenarios"].items():
        agents = {}
        for label, a in e["agents"].items():
            rows: List[Dict[str, Any]] = []
            for doc in a["docs"]:
                s = doc["summary"]
                p = doc["_paired"]
                rows.append(
                    {
                        "seed": doc["seed"],
                        "mean_pushes": round(s["mean_pushes"], 4),
                        "mean_pushes_ci95": [round(v, 4) for v in s["mean_pushes_ci95"]],
                        "first_iteration_pushes": round(
                            float(np.mean([r["iterations"][0]["pushes"] for r in doc["runs"]])), 4
                        ),
                        "ladder": {str(r["tolerance_mm"]): round(r["success_rate"], 4) for r in s["ladder"]["rungs"]},
                        "vs_greedy": None
                        if p["pushes"] is None
                        else {
                            "pushes": round(p["pushes"]["mean_difference"], 4),
                            "pushes_ci95": [round(v, 4) for v in p["pushes"]["ci95"]],
                            "ladder": {
                                str(r["tolerance_mm"]): {
                                    "difference": round(r["mean_difference"], 4),
                                    "ci95": [round(v, 4) for v in r["ci95"]],
                                }
                                for r in p["ladder"]
                            },
                        },
                    }
                )
            agents[label] = {"spec": a["spec"], "seeds": rows}
        out["scenarios"][sc] = {
            "prior_weight": e["prior_weight"],
            "prior_meta": e["prior_meta"],
            "train_seconds": None if e["train_seconds"] is None else round(e["train_seconds"], 1),
            "agents": agents,
        }
    return out


def markdown(out: Dict[str, Any]) -> str:
    """One row per scenario and agent: pushes per iteration on each seed (with the paired
    difference from the greedy map and its CI) and the success rate at 1 mm."""
    lines = [
        "| table | agent | " + " | ".join(f"seed {s}: pushes (vs greedy, 95% CI)" for s in out["seeds"]) + " | ≤1 mm |",
        "|---|---|" + "---|" * len(out["seeds"]) + "---|",
    ]
    for sc, e in out["scenarios"].items():
        for label, a in e["agents"].items():
            cells = []
            for r in a["seeds"]:
                v = r["vs_greedy"]
                cells.append(
                    f"{r['mean_pushes']:.2f}"
                    + (
                        ""
                        if v is None
                        else f" ({v['pushes']:+.2f}, {v['pushes_ci95'][0]:+.2f} to {v['pushes_ci95'][1]:+.2f})"
                    )
                )
            ok = min(r["ladder"]["1"] for r in a["seeds"])
            lines.append(f"| {sc} | {label} | " + " | ".join(cells) + f" | {ok:.0%} |")
    return "\n".join(lines)
