"""``pmet benchmark-agents``: the map agents beyond the paper against the paper's greedy map, in
the same protocol, on four tables and several evaluation seeds.

**Seeds.** Every choice among variants is made on validation seeds, and each figure is then
reported once on the evaluation seeds:

- the priors are trained with :func:`pmet.learn.prior.train_prior` on harness seed 1000 and their
  weight chosen on 1001 (:func:`pmet.learn.prior.train_shape_prior` likewise);
- the lookahead's ``score`` and ``depth`` are chosen here, on ``--validation-seed`` (1001): each
  variant of :data:`LOOKAHEAD_VARIANTS` is evaluated on every table, and the one with the fewest
  pushes to goal on average over the tables is the one evaluated (alone) on the evaluation
  seeds, greedy and prior-started;
- the evaluation seeds (``--seeds``, 0 and 1) are disjoint from both.

For every scenario it evaluates the greedy map, the lookahead, the prior-started map and the
prior-started lookahead with :func:`pmet.evaluation.evaluate` on each evaluation seed, and
reports each agent's paired difference from the greedy map (same trial seeds: same tables,
start poses and goals) in pushes to goal and on the tolerance ladder. On a table whose object
the shape prior (trained on ``peanut``, ``ellipse`` and the sticky peanut tables) never saw,
``kidney`` by default, it also evaluates the shape-prior agents: the transfer test. It writes
``agents.json`` (every figure, the validation scores included), ``agents_curves.png`` (pushes
to goal per iteration, all agents) and prints a Markdown table.
"""

from __future__ import annotations

import json
import operator
import os
import time
from typing import Any, Dict, List, Sequence, Tuple

import numpy as np

from pmet._core import DEFAULT_MAX_PUSHES

__all__ = ["AGENTS", "LOOKAHEAD_VARIANTS", "choose_lookahead", "main"]

AGENTS = (
    ("map (paper, greedy)", "manipulation_map"),
    ("map + lookahead", "lookahead"),
    ("map prior", "map_prior:{prior}"),
    ("map prior + lookahead", "prior_lookahead:{prior}"),
)
"""(label, agent) of the agents compared; ``{prior}`` is the scenario's prior file, and the
lookahead agents use the configuration chosen on the validation seed."""

SHAPE_AGENTS = (
    ("shape prior (object unseen)", "map_prior:{shape}"),
    ("shape prior + lookahead (object unseen)", "prior_lookahead:{shape}"),
)
"""The agents of the transfer test, on every table whose object the shape prior never saw."""

LOOKAHEAD_VARIANTS: Tuple[Tuple[str, Dict[str, Any]], ...] = (
    ("depth 2, beam 64, path", {"depth": 2, "beam": 64, "score": "path"}),
    ("depth 2, beam 64, final", {"depth": 2, "beam": 64, "score": "final"}),
    ("depth 3, beam 16, path", {"depth": 3, "beam": 16, "score": "path"}),
    ("depth 3, beam 16, final", {"depth": 3, "beam": 16, "score": "final"}),
)
"""The lookahead configurations (``LookaheadConfig`` fields) chosen among on validation: the
score of a planned sequence (the sum of its predicted errors, or the last) and how deep it
plans, at a beam that keeps a decision within the 20 ms budget."""


def _lookahead_agent(label: str, config: Dict[str, Any], prior_path: str = ""):
    """The lookahead map agent with ``config`` (prior-started from ``prior_path`` if given), as
    a resolved agent of :mod:`pmet.agents.registry`."""
    from pmet.agents import ManipulationMapAgent
    from pmet.agents.prior import prior_factory
    from pmet.agents.registry import ResolvedAgent

    if prior_path:
        f = prior_factory(prior_path, dict(config))
        return ResolvedAgent(label, f, False, f.trained_trial_seeds)
    return ResolvedAgent(label, lambda ctx: ManipulationMapAgent.for_context(ctx, lookahead=dict(config)))


def choose_lookahead(
    scenarios: List[str], seed: int, trials: int, iterations: int, prior_path: str = ""
) -> Tuple[Dict[str, Any], List[Dict[str, Any]]]:
    """The lookahead configuration of :data:`LOOKAHEAD_VARIANTS` with the fewest pushes to goal
    on average over ``scenarios`` on harness seed ``seed`` (the first on a tie), and every
    variant's scores; with ``prior_path``, of the lookahead started from that prior. On a
    suite split (``suite:validation``) ``trials`` is its first tables."""
    from pmet.evaluation.runner import evaluate

    scores = []
    for label, config in LOOKAHEAD_VARIANTS:
        per = {}
        for sc in scenarios:
            doc = evaluate(_lookahead_agent(label, config, prior_path), sc, trials, iterations, seed, progress=False)
            per[sc] = round(doc["summary"]["pushes_to_goal"], 4)
        mean = float(np.mean(list(per.values())))
        scores.append({"variant": label, "config": config, "pushes_to_goal": per, "mean": round(mean, 4)})
        print(f"validation seed {seed}: lookahead {label:26} {mean:.3f} pushes to goal", flush=True)
    best = min(range(len(scores)), key=lambda k: (scores[k]["mean"], k))
    return dict(scores[best]["config"]), scores


def _decision_ms(agent: Any, scenario: str, seed: int, iterations: int = 40) -> float:
    """Mean wall time of one decision (``act``) of an agent over the pushes of one evaluation
    trial (:func:`pmet.evaluation.run_trial`, so the agent is given what an evaluation gives it),
    ms."""
    from pmet.agents.registry import ResolvedAgent, resolve_agent
    from pmet.evaluation.runner import run_trial

    inner = resolve_agent(agent)
    spent: List[float] = []

    class Timed:
        def __init__(self, pol):
            self.pol = pol

        def reset_trial(self, info, **truth):
            self.pol.reset_trial(info, **truth)

        def act(self, obs, info, **truth):
            t = time.perf_counter()
            a = self.pol.act(obs, info, **truth)
            spent.append(time.perf_counter() - t)
            return a

        def observe(self, obs, reward, terminated, info, **truth):
            self.pol.observe(obs, reward, terminated, info, **truth)

    timed = ResolvedAgent(
        inner.label, lambda ctx: Timed(inner.factory(ctx)), inner.privileged, inner.trained_trial_seeds
    )
    run_trial(timed, scenario, iterations, DEFAULT_MAX_PUSHES, "continuous", 0, seed)
    return float(np.mean(spent)) * 1e3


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


def _agent(spec: str, prior: str, shape: str, lookahead: Dict[str, Any], label: str):
    """The agent of an :data:`AGENTS` entry: a specification string, or the lookahead with the
    chosen configuration."""
    if spec == "lookahead":
        return _lookahead_agent(label, lookahead)
    if spec.startswith("prior_lookahead:"):
        return _lookahead_agent(label, lookahead, spec.partition(":")[2].format(prior=prior, shape=shape))
    return spec.format(prior=prior, shape=shape)


def _spec_text(spec: str, prior: str, shape: str, lookahead: Dict[str, Any]) -> str:
    """What an :data:`AGENTS` entry ran, as a runnable ``--agent`` (the lookahead entries with
    the chosen configuration, which is ``LookaheadConfig``'s default when the validation picks
    it)."""
    name = {"lookahead": "manipulation_map_lookahead", "prior_lookahead": "map_prior_lookahead"}
    kind, _, rest = spec.partition(":")
    text = name.get(kind, kind) + (":" + rest.format(prior=prior, shape=shape) if rest else "")
    return text + (f" (lookahead {json.dumps(lookahead, sort_keys=True)})" if kind in name else "")


def _shape_prior(shape_path: str, report: Dict[str, Any]):
    """The shape prior saved at ``shape_path``, trained and saved there when absent."""
    from pmet.agents.prior import load_prior
    from pmet.learn.prior import train_shape_prior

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
    return shape


def _map_prior(sc: str, path: str):
    """The outline prior of ``sc`` saved at ``path`` (trained and saved there when absent) and
    its training time (None when read)."""
    from pmet.agents.prior import OutlinePrior
    from pmet.learn.prior import train_prior

    t0 = time.perf_counter()
    if os.path.exists(path):
        prior = OutlinePrior.load(path)
        _check_defaults(path, prior.meta, ("seed", "trials", "iterations", "validation_trials"), train_prior)
        train_s = None
    else:
        prior = train_prior(sc, progress=False)
        prior.save(path)
        train_s = time.perf_counter() - t0
    return prior, train_s


def _evaluate_seeds(agent, spec, label: str, sc: str, seeds, trials: int, iterations: int, entry) -> list:
    """``agent`` on ``sc`` at every evaluation seed, each paired with the greedy map's document
    of the same seed (``entry``'s, evaluated first)."""
    from pmet.evaluation.compare import ladder_difference, paired_difference
    from pmet.evaluation.runner import evaluate

    per_seed = []
    for seed in seeds:
        doc = evaluate(agent, sc, trials, iterations, seed, progress=False)
        base = doc if spec == "manipulation_map" else entry["agents"]["map (paper, greedy)"]["docs"][len(per_seed)]
        per_seed.append(doc)
        if doc is not base:
            d = paired_difference(doc, base, seed)
            lad = ladder_difference(doc, base, seed)
        else:
            d, lad = None, None
        s = doc["summary"]
        print(
            f"{sc:20} seed {seed} {label:24} {s['pushes_to_goal']:.2f} pushes to goal "
            + (
                ""
                if d is None
                else f"({d['mean_difference']:+.2f} vs greedy, CI {d['ci95'][0]:+.2f}..{d['ci95'][1]:+.2f})"
            ),
            flush=True,
        )
        doc["_paired"] = {"pushes": d, "ladder": lad}
    return per_seed


def main(
    scenarios: Sequence[str] = ("peanut", "kidney", "peanut-sticky-small", "peanut-sticky-large"),
    seeds: Sequence[int] = (0, 1),
    validation_seed: int = 1001,
    trials: int = 30,
    iterations: int = 10,
    out: str = "results/agents",
    models: str = "models",
) -> int:
    """Compare the map agents on ``scenarios``, each on every evaluation seed of ``seeds``
    (``trials`` × ``iterations``), the lookahead chosen on ``validation_seed`` (never an
    evaluation seed); the priors are read from ``models`` (trained and saved there when absent).
    Writes ``agents.json`` and ``agents_curves.png`` to ``out`` and prints the table."""
    from pmet.errors import InvalidArgumentError
    from pmet.plots import agent_curves

    scenarios = list(scenarios)
    try:
        seeds = [operator.index(s) for s in seeds]
    except TypeError:
        raise InvalidArgumentError(f"invalid argument `seeds` = {seeds!r}: a list of integers") from None
    if not seeds or min(seeds) < 0:
        raise InvalidArgumentError(f"invalid argument `seeds` = {seeds!r}: at least one seed, each >= 0")
    if validation_seed in seeds:
        raise InvalidArgumentError(
            f"invalid argument `validation_seed` = {validation_seed}: it is also an evaluation seed; "
            "a choice made on the evaluation seeds would be reported on them"
        )
    os.makedirs(out, exist_ok=True)
    os.makedirs(models, exist_ok=True)
    report: Dict[str, Any] = {
        "trials": trials,
        "iterations": iterations,
        "seeds": seeds,
        "validation_seed": validation_seed,
        "scenarios": {},
    }
    shape_path = os.path.join(models, "prior-shape.json")
    shape = _shape_prior(shape_path, report)
    lookahead, validation = choose_lookahead(scenarios, validation_seed, trials, iterations)
    report["lookahead"] = {"chosen": lookahead, "validation": validation}
    unseen_shape = {"peanut-sticky-small": "peanut", "peanut-sticky-large": "peanut"}
    priors = {}
    for sc in scenarios:
        path = os.path.join(models, f"prior-{os.path.splitext(os.path.basename(sc))[0]}.json")
        priors[sc] = path
        prior, train_s = _map_prior(sc, path)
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
            agent = _agent(spec, path, shape_path, lookahead, label)
            per_seed = _evaluate_seeds(agent, spec, label, sc, seeds, trials, iterations, entry)
            entry["agents"][label] = {"spec": _spec_text(spec, path, shape_path, lookahead), "docs": per_seed}
        report["scenarios"][sc] = entry
    # decision time of each planner on the first table, measured in the env (wall clock, this machine)
    sc0 = scenarios[0]
    decision = {
        label: round(_decision_ms(_agent(spec, priors[sc0], shape_path, lookahead, label), sc0, seeds[0]), 3)
        for label, spec in AGENTS
    }
    summary = _compact(report, decision)
    with open(os.path.join(out, "agents.json"), "w") as f:
        json.dump(summary, f, indent=1, sort_keys=True)
        f.write("\n")
    agent_curves(
        {sc: {label: a["docs"][0] for label, a in e["agents"].items()} for sc, e in report["scenarios"].items()},
        os.path.join(out, "agents_curves.png"),
    )
    print(markdown(summary))
    print(f"wrote {os.path.join(out, 'agents.json')} and {os.path.join(out, 'agents_curves.png')}")
    return 0


def _compact(report: Dict[str, Any], decision: Dict[str, float]) -> Dict[str, Any]:
    """The report without the per-iteration runs: per scenario, agent and seed the summary
    figures and the paired differences from the greedy map."""
    out: Dict[str, Any] = {
        k: report[k]
        for k in (
            "trials",
            "iterations",
            "seeds",
            "validation_seed",
            "lookahead",
            "shape_train_seconds",
            "shape_prior_meta",
        )
    }
    out["decision_ms"] = {"scenario": next(iter(report["scenarios"])), **decision}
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
                        "pushes_to_goal": round(s["pushes_to_goal"], 4),
                        "pushes_to_goal_ci95": [round(v, 4) for v in s["pushes_to_goal_ci95"]],
                        "first_iteration_pushes_to_goal": round(s["per_iteration"][0]["pushes_to_goal"], 4),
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
    """One row per scenario and agent: pushes to goal on each seed with its 95% CI and the
    paired difference from the greedy map (with its CI), and the success rate at 1 mm."""
    lines = [
        "| table | agent | "
        + " | ".join(f"seed {s}: pushes to goal (95% CI); vs greedy (95% CI)" for s in out["seeds"])
        + " | ≤1 mm |",
        "|---|---|" + "---|" * len(out["seeds"]) + "---|",
    ]
    for sc, e in out["scenarios"].items():
        for label, a in e["agents"].items():
            cells = []
            for r in a["seeds"]:
                v = r["vs_greedy"]
                lo, hi = r["pushes_to_goal_ci95"]
                cells.append(
                    f"{r['pushes_to_goal']:.2f} ({lo:.2f}–{hi:.2f})"
                    + (
                        ""
                        if v is None
                        else f"; {v['pushes']:+.2f} ({v['pushes_ci95'][0]:+.2f} to {v['pushes_ci95'][1]:+.2f})"
                    )
                )
            ok = min(r["ladder"]["1"] for r in a["seeds"])
            lines.append(f"| {sc} | {label} | " + " | ".join(cells) + f" | {ok:.0%} |")
    return "\n".join(lines)
