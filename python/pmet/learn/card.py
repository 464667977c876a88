"""Shipped models: a training run's final model copied out of ``results/`` with a model card.

``pmet ship-model RUN --out models/NAME [--results FILE ...]`` copies what ``sb3:`` needs to
load and act (``model.zip``, ``meta.json`` and, for a learner trained in ``VecNormalize``, its
``obs_normalization.json``; never the replay buffer) and writes ``README.md``: what the model is,
how to score it, the training command, budget, training seed and trial seeds, wall time, reward
version and versions, and the figures of the results files given (evaluations of the model,
each named by its seeds and command). The card is made from those files alone, so it says
nothing that was not measured.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from typing import Any, Dict, List, Optional, Sequence

from pmet.errors import InvalidArgumentError
from pmet.learn.models import write_meta
from pmet.suite import split_name, split_of, version_of


def _score_where(scenario: str) -> str:
    """Where a model card says to score its model: the training scenario, or for a model
    trained on a suite split, the held-out ``test`` split of the same suite version (100 tables)."""
    if split_of(scenario) is None:
        return f"--scenario {scenario} --trials 10"
    return f"--scenario {split_name('test', version_of(scenario))} --tables 100"


ALGO_NAMES = {"dagger": "DAgger"}
"""How a card names an algorithm whose ``meta.json`` key is not its name (the rest as they are)."""


MODEL_FILES = ("model.zip", "meta.json", "obs_normalization.json")
"""What a shipped model holds besides its card (``obs_normalization.json`` only if the run has
one)."""


def _sha256(path: str) -> str:
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def _rung(doc: Dict[str, Any], mm: int) -> Optional[float]:
    for r in doc["summary"]["ladder"]["rungs"]:
        if r["tolerance_mm"] == mm:
            return r["success_rate"]
    return None


def _figure_row(doc: Dict[str, Any]) -> str:
    s = doc["summary"]
    lo, hi = s["pushes_to_goal_ci95"]
    outcomes = s["ladder"].get("outcomes", {})
    n = sum(outcomes.values()) or 1
    rates = " | ".join(f"{100 * (_rung(doc, mm) or 0):.0f} %" for mm in (1, 2, 5, 10))
    cmd = doc.get("provenance", {}).get("command")
    cmd = " ".join(cmd) if cmd else "(not recorded)"
    return (
        f"| {doc['scenario']} | {doc['seed']} | {doc['trials']}×{doc['iterations']} | "
        f"{s['pushes_to_goal']:.2f} ({lo:.2f}–{hi:.2f}) | {rates} | "
        f"{100 * outcomes.get('failure', 0) / n:.0f} % | `{cmd}` |"
    )


def _demonstrations_row(meta: Dict[str, Any]) -> List[str]:
    """The card's row on a learner's demonstrations (``train-curriculum --demos``), if any."""
    d = meta.get("demonstrations")
    if not d:
        return []
    return [
        f"| demonstrations | {d['pushes']:,} pushes of `{d['teacher']}` on {d['trials']} trials of {d['scenario']} "
        f"(harness seed {d['harness_seed']}), cloned with weight {d['bc_weight']:g}"
        f"{' where the critic rates them higher (Q filter)' if d['q_filter'] else ''}; with them the budget is "
        f"{meta['pushes_with_demonstrations']:,} pushes |"
    ]


def _rl_training(meta: Dict[str, Any]) -> List[str]:
    """The training section of a reinforcement learner's card (``pmet train``, ``train-curriculum``)."""
    hp = meta.get("hyperparameters", {})
    stages = meta.get("stages") or []
    curriculum = " → ".join(f"{1e3 * (st['success_tolerance'] or 0.001):g} mm for {st['pushes']:,}" for st in stages)
    return [
        "| | |",
        "|---|---|",
        f"| command | `{' '.join(meta['command']) if meta.get('command') else '(not recorded)'}` |",
        f"| budget | {meta.get('pushes_done', meta['pushes_budget']) if len(stages) > 1 else meta['pushes_budget']:,} "
        f"pushes{' in all' if len(stages) > 1 else ''} ({meta.get('episodes', '?'):,} episodes"
        f"{' in the last stage' if len(stages) > 1 else ''}) on {meta['num_envs']} envs |",
        *_demonstrations_row(meta),
        f"| training seed | {meta['seed']} (trial seeds from {meta.get('train_env_seed')}, never an evaluation's) |",
        f"| training success tolerance | {1e3 * (meta.get('success_tolerance') or 0.001):g} mm"
        f"{'; stages ' + curriculum if len(stages) > 1 else ''} |",
        f"| wall time | {meta.get('wall_time_s')} s{' (the last stage)' if len(stages) > 1 else ''} "
        f"({meta.get('pushes_per_s')} pushes/s, {meta.get('torch_threads', 1)} torch thread) |",
        f"| reward version | {meta.get('reward_version')}"
        + (f" (shaping γₛ {meta['shaping_gamma']:g})" if meta.get("shaping_gamma") is not None else "")
        + " |",
        f"| last 100 training episodes | {meta.get('last100_mean_pushes')} pushes, "
        f"{100 * (meta.get('last100_success_rate') or 0):.0f} % success |",
        f"| versions | {', '.join(f'{k} {v}' for k, v in meta.get('versions', {}).items())} |",
        "",
        f"Hyperparameters: `{json.dumps(hp, sort_keys=True)}`.",
    ]


def _dagger_training(meta: Dict[str, Any]) -> List[str]:
    """The training section of a DAgger student's card (``pmet train-dagger``): its rounds."""
    kw = meta.get("env_kwargs", {})
    rows = [
        f"| {r['round']} | {r['trials']} | {r['beta']:g} | {r['pushes']:,} | {r['student_pushes']:,} | "
        f"{r['dataset']:,} | {r['loss']:.4f} | {r['collected']['pushes_to_goal']:.2f}, "
        f"{100 * r['collected']['success']:.0f} % | {r['wall_s']} |"
        for r in meta["rounds"]
    ]
    return [
        "| | |",
        "|---|---|",
        f"| command | `{' '.join(meta['command']) if meta.get('command') else '(not recorded)'}` |",
        f"| teacher | `{meta['teacher']}` (labels every push; sees only the public info) |",
        f"| budget | {meta['pushes_total']:,} pushes in {len(meta['rounds'])} rounds |",
        *(
            [
                f"| shipped | the student of round {meta['rounds'][-1]['round']}, chosen on validation"
                + (
                    f"; the run went on to round {meta['rounds_run'][-1]['round']}"
                    if len(meta["rounds_run"]) > len(meta["rounds"])
                    else ""
                )
                + " |"
            ]
            if "rounds_run" in meta
            else []
        ),
        f"| student | MLP {' × '.join(str(n) for n in meta['net_arch'])} (tanh) on the vector observation, "
        f"{kw.get('shape_points', 0)} outline points, history {kw.get('history', 0)}, "
        f"{'the whole trial as evidence at ' + str(meta['evidence']) + ' places, ' if meta.get('evidence') else ''}"
        f"{'evidence dropout ' + format(meta['evidence_dropout'], 'g') + ', ' if meta.get('evidence_dropout') else ''}"
        "the relative features; "
        f"{meta['epochs']} epochs after each round, batch {meta['batch_size']}, Adam {meta['learning_rate']:g} |",
        f"| training seed | {meta['seed']} ({len(meta['trained_trial_seeds'])} trial seeds, never an evaluation's) |",
        f"| wall time | {meta.get('wall_time_s')} s ({meta.get('torch_threads', 1)} torch thread) |",
        f"| versions | {', '.join(f'{k} {v}' for k, v in meta.get('versions', {}).items())} |",
        "",
        "The rounds (pushes to goal and the 1 mm rate of each round's own trials, under its mix of pushes: a "
        "learning curve, not an evaluation):",
        "",
        "| round | trials | β | pushes | the student's | dataset | loss | its trials | wall s |",
        "|---|---|---|---|---|---|---|---|---|",
        *rows,
    ]


def model_card(name: str, meta: Dict[str, Any], results: Sequence[Dict[str, Any]], sha256: str) -> str:
    """The Markdown model card of model ``name`` from its run's ``meta.json`` and the results
    documents of its evaluations."""
    angles = bool(meta.get("env_kwargs", {}).get("push_angles", False))
    dagger = meta["algo"] == "dagger"
    what = (
        "learnt from its teacher's pushes, under no reward"
        if dagger
        else f"{meta['obs_mode']} observation, {meta['reward_mode']} reward"
    )
    lines: List[str] = [
        f"# {name}",
        "",
        f"A {ALGO_NAMES.get(meta['algo'], meta['algo'])} policy for `{'PMETPushAngles-v0' if angles else 'PMETPush-v0'}` on `{meta['scenario']}`, trained by pmet "
        f"{meta.get('versions', {}).get('pmet', '?')}"
        + ("" if dagger else f" under reward version {meta.get('reward_version')}")
        + f" ({what}, {meta['action_mode']} actions"
        f"{', privileged' if meta.get('privileged') else ''}"
        f"{'; the relative features appended' if meta.get('features') else ''}"
        f"{'; observations normalized by the statistics in obs_normalization.json' if meta.get('normalize') or dagger else ''}"
        f"). `model.zip` has SHA-256 `{sha256[:16]}…`.",
        "",
        "Score it on any seed (the evaluation protocol: fresh trials, the tolerance ladder, pushes to goal "
        "counting a miss as the budget):",
        "",
        "```bash",
        f"pmet eval --agent sb3:models/{name} {_score_where(meta['scenario'])} --iterations 10 --seed 0"
        + (" --push-angles" if angles else ""),
        "```",
        "",
        "## Training",
        "",
        *(_dagger_training(meta) if dagger else _rl_training(meta)),
        "",
        "## Figures",
        "",
    ]
    if results:
        lines += [
            "Each row is one results file of this model, by the command beside it (which names the training "
            "directory this model was copied from: the same files). Pushes to goal with a bootstrap 95 % CI over "
            "trials; the rates are the shares of iterations within each tolerance.",
            "",
            "| scenario | evaluation seed | trials × iterations | pushes to goal (95 % CI) | ≤ 1 mm | ≤ 2 mm "
            "| ≤ 5 mm | ≤ 10 mm | ended by failure | command |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        lines += [_figure_row(d) for d in results]
    else:
        lines.append("No evaluation was given when this card was written.")
    return "\n".join(lines) + "\n"


def checkpoint_meta(meta: Dict[str, Any], checkpoint: str) -> Dict[str, Any]:
    """The ``meta.json`` of a run's checkpoint ``model-<checkpoint>.zip`` shipped as a model: the
    run's, with ``checkpoint``; for a DAgger round ``rR``, the rounds and pushes up to R only
    (the student of round R learnt from those) and the wall time at its end, the whole run's
    rounds kept as ``rounds_run``."""
    meta = {**meta, "checkpoint": checkpoint}
    if meta.get("algo") == "dagger":
        rounds = [r for r in meta["rounds"] if f"r{r['round']}" == checkpoint]
        if not rounds:
            raise InvalidArgumentError(
                f"invalid argument `checkpoint` = {checkpoint!r}: the run's rounds are "
                f"{', '.join('r' + str(r['round']) for r in meta['rounds'])}"
            )
        upto = [r for r in meta["rounds"] if r["round"] <= rounds[0]["round"]]
        meta |= {"rounds_run": meta["rounds"], "rounds": upto, "pushes_total": sum(r["pushes"] for r in upto)}
        meta["wall_time_s"] = upto[-1]["wall_s"]
        meta["trained_trial_seeds"] = meta["trained_trial_seeds"][: sum(r["trials"] for r in upto)]
    return meta


def ship_model(
    run: str, out: str, results: Sequence[str] = (), name: Optional[str] = None, checkpoint: Optional[str] = None
) -> str:
    """Copy training run ``run``'s final model (:data:`MODEL_FILES`) to ``out`` and write its
    model card ``README.md`` there, with the figures of the results files ``results`` (each an
    evaluation of this very model: its ``agent`` must name ``run`` or ``out``).

    Args:
        run: the training directory (``pmet train --out RUN``), holding ``model.zip`` and
            ``meta.json``.
        out: the directory to write (created; a model there is replaced).
        results: results files of the model's evaluations (``pmet eval --agent sb3:RUN``).
        name: the model's name in the card (default: ``out``'s last component).
        checkpoint: ship ``run/model-<checkpoint>.zip`` (and its observation statistics) instead
            of the final model, with :func:`checkpoint_meta`. Default None: the final model.

    Returns:
        The card's path.
    """
    for f in ("model.zip", "meta.json"):
        if not os.path.isfile(os.path.join(run, f)):
            raise InvalidArgumentError(f"invalid argument `run` = {run!r}: no {f} (a pmet train directory)")
    with open(os.path.join(run, "meta.json")) as f:
        meta = json.load(f)
    files = {f: f for f in MODEL_FILES}
    if checkpoint is not None:
        z = os.path.join(run, f"model-{checkpoint}.zip")
        if not os.path.isfile(z):
            raise InvalidArgumentError(f"invalid argument `checkpoint` = {checkpoint!r}: no {z}")
        meta = checkpoint_meta(meta, checkpoint)
        files = {
            "model.zip": f"model-{checkpoint}.zip",
            "obs_normalization.json": f"obs_normalization-{checkpoint}.json",
        }
    docs = []
    model_of_run = os.path.join(run, files["model.zip"])
    targets = {os.path.abspath(p) for p in (out, os.path.join(out, "model.zip"), model_of_run)}
    if checkpoint is None:
        targets.add(os.path.abspath(run))
    for p in results:
        with open(p) as f:
            d = json.load(f)
        agent = str(d.get("agent", ""))
        if not (agent.startswith("sb3:") and os.path.abspath(agent[4:]) in targets):
            raise InvalidArgumentError(
                f"invalid argument `results` = {p!r}: an evaluation of {agent!r}, not of this model ({run})"
            )
        docs.append(d)
    os.makedirs(out, exist_ok=True)
    for f, src in files.items():
        if os.path.isfile(os.path.join(run, src)):
            shutil.copyfile(os.path.join(run, src), os.path.join(out, f))
    if checkpoint is not None:
        write_meta(out, meta)
    card = os.path.join(out, "README.md")
    with open(card, "w") as f:
        f.write(
            model_card(
                name or os.path.basename(os.path.normpath(out)), meta, docs, _sha256(os.path.join(out, "model.zip"))
            )
        )
    return card
