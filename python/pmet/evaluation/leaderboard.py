"""The leaderboard: results files of many agents on suite splits (or scenarios) as one Markdown
table and one self-contained HTML page (``pmet leaderboard RESULTS...``; docs/leaderboard.md).

- **Rows**: agents × splits (or scenarios), each with pushes to goal (1 mm; a miss counts as the
  budget) and its bootstrap CI over tables, the ladder's success rates, the paired difference
  from the greedy map on the same tables with its CI, and where the row comes from: its training
  (a model's budget and seed, read beside the model), evaluation seed, command and versions.
  Privileged rows (given the ground truth) are ranked apart, below the others.
- **The page** adds the ladder curves, pushes to goal per table and per family as plots (PNG,
  inlined), and the per-family table.
- **Checks**: every file is checked against its own records (:mod:`pmet.evaluation.verify`): a
  summary, CI, ladder, seed, table or protocol that disagrees with the per-iteration records, or
  a file without ``privileged`` or ``sealed``, is refused; with ``--trust`` only files signed by
  the trusted keys are accepted, and each row shows its signature. Rows of agents that ran in
  process are ranked apart; a row is paired with the greedy map of its own key and seed only.
  Under a key, each submitted agent gets a seed of its own (:func:`pmet.evaluation.keys.check_ledger`),
  so the map may run once per seed: each of its runs is a row, with its seed.
- **Refusals**: files of different schemas or suite versions, or two files of one agent on one
  split at one scale, are never put in one table. Files of one split at several scales (tables ×
  iterations) are grouped by scale, each group with its own map row.
"""

from __future__ import annotations

import base64
import html
import io
import json
import os
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from pmet._core import DEFAULT_MAX_PUSHES
from pmet.errors import InvalidArgumentError
from pmet.evaluation.compare import paired_difference
from pmet.evaluation.protocol import LADDER_MM
from pmet.evaluation.results import pushes_to_goal
from pmet.evaluation.stats import per_trial

BASELINE = "manipulation_map"
"""The agent every row's paired difference is taken from."""

HEADROOM = "lookahead_true_state_reference"
"""The privileged planner whose reduction from the map is the gap that each row's share is of:
how far the physics lets an agent go (:mod:`pmet.agents.oracle`)."""


def _split_of(doc: Dict[str, Any]) -> str:
    """The split (or scenario) of a document, at any scale; a later suite version's split apart
    (``test@2``: other tables), and the angled action's track apart (``test, angled``): its
    action space differs, so its rows pair with the angled map only."""
    suite = doc.get("suite")
    where = str(doc["scenario"]) if suite is None else suite["split"]
    if suite is not None and suite.get("version", 1) != 1:
        where += f"@{suite['version']}"
    return where + (", angled" if doc.get("push_angles") else "")


def _add_shares(out: List[Dict[str, Any]]) -> None:
    """Give each row its share of the gap between the map and the :data:`HEADROOM` planner on
    its split: its relative reduction from its own map over the planner's (each paired with the
    map on its own trials, at its own scale). None without a planner row that beats the map."""
    gaps = {
        r["split"]: (-r["vs_map"]["relative"], r)
        for r in out
        if r["agent"] == HEADROOM and r["vs_map"] is not None and r["vs_map"]["relative"] < 0
    }
    for r in out:
        gap = gaps.get(r["split"])
        ok = gap is not None and r["vs_map"] is not None and r["agent"] != HEADROOM
        r["share_of_gap"] = -r["vs_map"]["relative"] / gap[0] if ok else None


def load(paths: Sequence[str], trust: Sequence[str] = ()) -> List[Dict[str, Any]]:
    """The results documents at ``paths``, each checked against its own records
    (:func:`pmet.evaluation.verify.check_document`: a hand-edited file, or one without
    ``privileged`` or ``sealed``, is refused, naming the file and the field), with ``trust``
    (public keys) each signed by one of them, and together checked to belong in one table: one
    schema, one suite version (or none), at most one file per agent and split."""
    from pmet.evaluation.verify import load_checked

    if not paths:
        raise InvalidArgumentError("invalid argument `results`: no results file given")
    for p in paths:
        try:
            with open(p) as f:
                doc = json.load(f)
        except (OSError, ValueError) as e:
            raise InvalidArgumentError(f"invalid argument `results`: {p}: {e}") from None
        if not isinstance(doc, dict) or "runs" not in doc or "summary" not in doc:
            raise InvalidArgumentError(f"invalid argument `results`: {p} is not a pmet results file")
    docs = load_checked(paths, trust)
    for doc, p in zip(docs, paths):
        doc["_path"] = p
    schemas = sorted({d["schema_version"] for d in docs})
    if len(schemas) > 1:
        raise InvalidArgumentError(
            f"the results files have different schemas {schemas}: re-evaluate them with one pmet version "
            "(a leaderboard never mixes them)"
        )
    suites = sorted({json.dumps(d.get("suite", {}).get("version")) for d in docs})
    if len(suites) > 1:
        raise InvalidArgumentError(
            f"the results files come from different suite versions {suites}: their tables differ, so their "
            "figures are never compared"
        )
    if len({(d["trials"], d["iterations"]) for d in docs}) > 1:  # a split at two scales: two groups
        for d in docs:
            d["_where"] = f"{_where(d)} ({d['trials']}×{d['iterations']})"
    seen: Dict[Tuple[Any, ...], str] = {}
    for d in docs:
        # the map may run once per evaluation seed (each submission's own trials, to pair with)
        key = (d["agent"], _where(d)) + ((d["seed"], d.get("key_commitment")) if d["agent"] == BASELINE else ())
        if key in seen:
            raise InvalidArgumentError(
                f"two results files of {key[0]} on {key[1]}: {seen[key]} and {d['_path']}; give one"
            )
        seen[key] = d["_path"]
    return docs


def _where(doc: Dict[str, Any]) -> str:
    """The split (``test``) of a suite document, else its scenario; where :func:`load` found
    files of more than one scale, with the document's tables × iterations (``test
    (100×10)``), so that each row is compared with the map at its own scale."""
    return doc["_where"] if "_where" in doc else _split_of(doc)


def command(doc: Dict[str, Any]) -> str:
    """The ``pmet eval`` command that reproduces ``doc``."""
    where = f"--scenario {doc['scenario']} " + (
        f"--tables {doc['suite']['tables']}" if "suite" in doc else f"--trials {doc['trials']}"
    )
    extra = "" if doc["max_pushes"] == DEFAULT_MAX_PUSHES else f" --max-pushes {doc['max_pushes']}"
    extra += "" if doc["action_mode"] == "continuous" else f" --action-mode {doc['action_mode']}"
    extra += " --push-angles" if doc.get("push_angles") else ""
    extra += " --sandbox" if doc.get("sandbox") else "" if doc.get("sealed") else " --in-process"
    extra += " --secret KEY" if doc.get("key_commitment") else ""
    return f"pmet eval --agent {doc['agent']} {where} --iterations {doc['iterations']} --seed {doc['seed']}{extra}"


def _config_prior(path: str) -> bool:
    """Does the map configuration file at ``path`` name a prior (False if it cannot be read)?"""
    try:
        with open(path) as f:
            return json.load(f).get("prior") is not None
    except (OSError, ValueError, AttributeError):
        return False


def training(doc: Dict[str, Any]) -> str:
    """How the row's agent was trained: a model's budget, seed and scenario from the
    ``meta.json`` beside it (``sb3:PATH``); the map agents learn within each trial."""
    agent = str(doc["agent"])
    if agent.startswith("sb3:"):
        path = agent[4:]
        meta_path = os.path.join(path if os.path.isdir(path) else os.path.dirname(path), "meta.json")
        try:
            with open(meta_path) as f:
                m = json.load(f)
        except (OSError, ValueError):
            return "a model (no meta.json beside it)"
        kw = m.get("env_kwargs", {})
        extra = f", {kw['num_tables']} tables" if kw.get("num_tables") else ""
        extra += f", {kw['shape_points']} shape points" if kw.get("shape_points") else ""
        extra += f", a history of {kw['history']} pushes" if kw.get("history") else ""
        extra += f", the trial's evidence at {m['evidence']} places" if m.get("evidence") else ""
        checkpoint = os.path.basename(path).removeprefix("model-").removesuffix(".zip")
        stages = m.get("stages") or []
        if checkpoint.isdigit():
            pushes = int(checkpoint)
        elif stages:  # a curriculum: every stage's pushes, its last stage's budget being one of them
            pushes = sum(int(st["pushes"]) for st in stages)
            mm = " → ".join(f"{st['success_tolerance'] * 1e3:g}" for st in stages)
            extra += f", curriculum {mm} mm"
        elif m.get("algo") == "dagger":  # a student: its rounds' pushes, from its teacher
            pushes = int(m.get("pushes_total", 0))
            extra += f", {len(m.get('rounds', []))} rounds from {m.get('teacher')}"
        else:
            pushes = m.get("pushes_budget", 0)
        demo = m.get("demonstrations")
        if demo:  # a learner from demonstrations: the teacher's pushes are the budget's too
            pushes += int(demo["pushes"])
            extra += f", {int(demo['pushes']):,} of the pushes demonstrated by {demo['teacher']}"
        name = "DAgger" if m.get("algo") == "dagger" else m.get("algo")
        return f"{name} {pushes:,} pushes on {m.get('scenario')}{extra}, seed {m.get('seed')}"
    if agent.startswith(("map_prior", "shape_prior")) or (
        agent.startswith("map_config:") and _config_prior(agent[len("map_config:") :])
    ):
        return "a prior learned offline, then online within each trial"
    if agent.startswith("manipulation_map"):
        return "none: learns within each trial"
    return "—"


def rows(docs: Sequence[Dict[str, Any]]) -> List[Dict[str, Any]]:
    """One row per document: agent, split, privileged, tables, pushes to goal and CI, the
    ladder's rates, the iterations' outcomes and the tables with an iteration that missed, the
    paired difference from the greedy map on the same split (None for the
    map itself or without one), training, seed, command, versions. Sorted by split, then
    non-privileged before privileged, then pushes to goal."""
    base = {(_where(d), d.get("key_commitment"), d["seed"]): d for d in docs if d["agent"] == BASELINE}
    out = []
    for d in docs:
        s = d["summary"]
        rungs = {r["tolerance_mm"]: r for r in s["ladder"]["rungs"]}
        diff = None
        # paired only on the same trials: the same key (or none), seed and scale
        b = base.get((_where(d), d.get("key_commitment"), d["seed"]))
        if b is not None and d is not b:
            pd = paired_difference(d, b, seed=d["seed"])
            mean_b = float(b["summary"]["pushes_to_goal"])
            diff = {
                "pushes": pd["mean_difference"],
                "ci95": pd["ci95"],
                "relative": pd["mean_difference"] / mean_b if mean_b else float("nan"),
            }
        out.append(
            {
                "agent": d["agent"],
                "where": _where(d),
                "split": _split_of(d),
                "privileged": bool(d.get("privileged")),
                "sealed": bool(d.get("sealed")),
                "ran": _ran(d),
                "verified": d.get("_verified"),
                "key": d.get("key_commitment"),
                "tables": d["trials"],
                "iterations": d["iterations"],
                "pushes_to_goal": s["pushes_to_goal"],
                "ci95": s["pushes_to_goal_ci95"],
                "rates": {t: rungs[t]["success_rate"] for t in LADDER_MM},
                "outcomes": dict(s["ladder"]["outcomes"]),
                "tables_missed": sum(any(i["reached_mm"]["1"] is None for i in r["iterations"]) for r in d["runs"]),
                "vs_map": diff,
                "training": training(d),
                "seed": d["seed"],
                "command": command(d),
                "versions": f"pmet {d.get('pmet_version')}, schema {d['schema_version']}"
                + (f", suite v{d['suite']['version']}" if "suite" in d else ""),
            }
        )
    _add_shares(out)
    out.sort(key=lambda r: (r["where"], r["privileged"], not r["sealed"], r["pushes_to_goal"], r["seed"]))
    return out


def _ran(doc: Dict[str, Any]) -> str:
    """How the row's agent ran: in the sandbox, sealed, or in process (which could reach what
    scored it), and on public or private seeds."""
    how = "sandbox" if doc.get("sandbox") else "sealed" if doc.get("sealed") else "in process"
    return how + (f", private key {doc['key_commitment'][:8]}" if doc.get("key_commitment") else "")


def _vs(r: Dict[str, Any]) -> str:
    v = r["vs_map"]
    if v is None:
        return "—"
    lo, hi = v["ci95"]
    return f"{v['pushes']:+.2f} ({lo:+.2f} to {hi:+.2f}), {v['relative']:+.0%}"


Block = Tuple[str, List[str], List[List[str]]]
"""One part of the leaderboard: a caption (may be empty), a table's header cells and its rows'
cells, as Markdown text. :func:`markdown` and :func:`page` render the same blocks."""


def blocks(docs: Sequence[Dict[str, Any]]) -> List[Block]:
    """The leaderboard's parts: the rows table (privileged rows apart), the per-family table,
    and each row's provenance."""
    rs = rows(docs)
    head = ["split", "agent", "seed", "pushes to goal (95 % CI)"] + [f"≤ {t} mm" for t in LADDER_MM]
    head += [
        "vs the greedy map, same trials (95 % CI)",
        "share of the gap to the headroom planner",
        "tables with a miss; iterations ended by failure / truncation",
    ]
    body: List[List[str]] = []
    for where in sorted({r["where"] for r in rs}):
        apart = unsealed = False
        for r in (r for r in rs if r["where"] == where):
            if r["privileged"] and not apart:
                body.append([where, "*privileged: given the ground truth*"] + [""] * (5 + len(LADDER_MM)))
                apart = True
            if not r["privileged"] and not r["sealed"] and not unsealed:
                body.append([where, "*in process: could reach what scored it*"] + [""] * (5 + len(LADDER_MM)))
                unsealed = True
            lo, hi = r["ci95"]
            cells = [f"{r['rates'][t]:.0%}" for t in LADDER_MM]
            o = r["outcomes"]
            misses = f"{r['tables_missed']} of {r['tables']}, {o.get('failure', 0)} / {o.get('truncation', 0)}"
            ptg = f"{r['pushes_to_goal']:.2f} ({lo:.2f}–{hi:.2f})"
            g = r["share_of_gap"]
            share = "—" if g is None else f"{g:.0%}" if g >= 0 else "none: worse than the map"
            body.append([where, r["agent"], str(r["seed"]), ptg, *cells, _vs(r), share, misses])
    out: List[Block] = [("", head, body)]
    planners = [r for r in rs if r["agent"] == HEADROOM and r["vs_map"] is not None]
    if planners:
        said = "; ".join(
            f"{r['split']}: {r['vs_map']['relative']:+.0%} on {r['tables']} tables × {r['iterations']} iterations"
            for r in planners
        )
        out.append(
            (
                f"The share of the gap is a row's relative difference from its map over the headroom planner's "
                f"({HEADROOM}, privileged: two pushes ahead on the true simulation; {said}), each paired with the "
                "map on its own trials.",
                [],
                [],
            )
        )
    fams = _family_block(docs)
    if fams is not None:
        out.append(("Pushes to goal per family (1 mm rate):", *fams))
    prov = [
        [r["where"], r["agent"], r["ran"], _signed(r), r["training"], f"`{r['command']}`", r["versions"]] for r in rs
    ]
    head = ["split", "agent", "ran", "signed", "training", "command", "versions"]
    out.append(("Where each row comes from:", head, prov))
    keys = {r["key"] for r in rs}
    if len(keys) > 1:
        out.append(
            (
                "Rows on different keys (or public and private) ran on different trials: each is paired with the "
                "greedy map of its own key and seed only.",
                [],
                [],
            )
        )
    return out


def _signed(r: Dict[str, Any]) -> str:
    return f"yes, {r['verified'][:12]}" if r["verified"] else "no"


def markdown(docs: Sequence[Dict[str, Any]]) -> str:
    """The leaderboard as Markdown (:func:`blocks`)."""
    parts = []
    for caption, head, body in blocks(docs):
        if not head:
            parts.append(caption)
            continue
        table = ["| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
        table += ["| " + " | ".join(r) + " |" for r in body]
        parts.append((caption + "\n\n" if caption else "") + "\n".join(table))
    return "\n\n".join(parts) + "\n"


def _family_block(docs: Sequence[Dict[str, Any]]) -> Optional[Tuple[List[str], List[List[str]]]]:
    suite = [d for d in docs if "suite" in d]
    if not suite:
        return None
    fams = sorted({f for d in suite for f in d["summary"]["families"]})
    body = []
    order = lambda d: (_where(d), bool(d.get("privileged")), d["summary"]["pushes_to_goal"], d["seed"])  # noqa: E731
    for d in sorted(suite, key=order):
        f = d["summary"]["families"]
        cells = [
            f"{f[k]['pushes_to_goal']:.2f} ({f[k]['success_rate']['1']:.0%}, {f[k]['tables']} tables)"
            if k in f
            else "—"
            for k in fams
        ]
        body.append([_where(d), d["agent"], str(d["seed"]), *cells])
    return ["split", "agent", "seed", *fams], body


def _png(fig) -> str:
    """The figure as a base64 PNG, one legend for all its panels on the right (the panels are
    too narrow for legends of their own)."""
    seen: Dict[str, Any] = {}
    for ax in fig.axes:
        for h, label in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(label, h)
    if seen:
        fig.legend(list(seen.values()), list(seen), loc="center right", fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, 0, 0.8 if seen else 1, 1))
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    return base64.b64encode(buf.getvalue()).decode()


def _label(agent: str) -> str:
    """A short plot label: ``NAME:PATH`` as ``NAME:`` and the path's last part, extension off."""
    name, sep, path = agent.partition(":")
    if not sep or not path:
        return agent
    return f"{name}:{os.path.splitext(os.path.basename(path.rstrip('/')))[0]}"


def plots(docs: Sequence[Dict[str, Any]]) -> Dict[str, str]:
    """The page's plots as base64 PNGs: ``ladder`` (success rate at each tolerance, per split),
    ``tables`` (pushes to goal on each table, per split) and ``families`` (pushes to goal per
    family, per split), one line or bar group per agent."""
    from pmet.plots import _plt

    plt = _plt()
    wheres = sorted({_where(d) for d in docs})
    out = {}
    # one colour per agent on every panel, so that the figure's one legend is right for all
    agents = list(dict.fromkeys(d["agent"] for d in docs))
    cmap = plt.get_cmap("tab10" if len(agents) <= 10 else "tab20")
    colour = {a: cmap(k % cmap.N) for k, a in enumerate(agents)}

    def panels():
        """A figure of one panel per split, :data:`PANELS_PER_ROW` to a row (the rest hidden),
        and its panels in order."""
        rows_ = -(-len(wheres) // PANELS_PER_ROW)
        cols = min(len(wheres), PANELS_PER_ROW)
        fig, axes = plt.subplots(rows_, cols, figsize=(11, 3.6 * rows_), squeeze=False)
        flat = list(axes.ravel())
        for ax in flat[len(wheres) :]:
            ax.set_visible(False)
        return fig, flat

    fig, axes = panels()
    for ax, w in zip(axes, wheres):
        for d in (d for d in docs if _where(d) == w):
            rates = [r["success_rate"] for r in d["summary"]["ladder"]["rungs"]]
            style = "--" if d.get("privileged") else "-"
            ax.plot(LADDER_MM, rates, marker="o", color=colour[d["agent"]], label=_label(d["agent"]), linestyle=style)
        ax.set(xscale="log", xticks=LADDER_MM, xticklabels=[str(t) for t in LADDER_MM], ylim=(0, 1.05))
        ax.set(title=w, xlabel="tolerance, mm", ylabel="iterations within it")
    out["ladder"] = _png(fig)
    plt.close(fig)
    fig, axes = panels()
    for ax, w in zip(axes, wheres):
        for d in (d for d in docs if _where(d) == w):
            per = per_trial(d["runs"], lambda i: pushes_to_goal(i, d["max_pushes"]))
            ax.plot(
                np.arange(len(per)), per, marker=".", linewidth=0.8, color=colour[d["agent"]], label=_label(d["agent"])
            )
        ax.set(title=w, xlabel="table (trial)", ylabel="pushes to goal")
    out["tables"] = _png(fig)
    plt.close(fig)
    suite = [d for d in docs if "suite" in d]
    if suite:
        fig, axes = panels()
        for ax, w in zip(axes, wheres):
            ds = [d for d in suite if _where(d) == w]
            fams = sorted({f for d in ds for f in d["summary"]["families"]})
            width = 0.8 / max(1, len(ds))
            for k, d in enumerate(ds):
                f = d["summary"]["families"]
                ax.bar(
                    np.arange(len(fams)) + k * width,
                    [f[x]["pushes_to_goal"] if x in f else 0 for x in fams],
                    width,
                    color=colour[d["agent"]],
                    label=_label(d["agent"]),
                )
            ax.set(title=w, ylabel="pushes to goal", xticks=np.arange(len(fams)) + 0.4 - width / 2)
            ax.set_xticklabels(fams, rotation=30, fontsize=8)
        out["families"] = _png(fig)
        plt.close(fig)
    return out


PLOT_TOP_PX = 64
"""Where the first plot starts on the page, px from the top (the header's height): the browser
test looks for it there."""

PLOT_HEIGHT_PX = 360
"""The height of one row of a plot's panels on the page, px."""

PANELS_PER_ROW = 3
"""Splits side by side in a plot; more go to further rows."""


def _title(docs: Sequence[Dict[str, Any]]) -> str:
    """``Leaderboard``, or ``Leaderboard: suite version N`` for a page of a later suite version."""
    versions = {d["suite"].get("version", 1) for d in docs if "suite" in d}
    return "Leaderboard" + (f": suite version {min(versions)}" if versions and versions != {1} else "")


def page(docs: Sequence[Dict[str, Any]], title: Optional[str] = None) -> str:
    """The self-contained HTML page: the plots first (at :data:`PLOT_TOP_PX`, each
    :data:`PLOT_HEIGHT_PX` tall per row of panels), then the tables of :func:`blocks`; its
    ``title`` is ``pmet`` and the Markdown's (None, the default)."""
    title = f"pmet {_title(docs).lower()}" if title is None else title
    rows_ = -(-len({_where(d) for d in docs}) // PANELS_PER_ROW)
    imgs = "".join(
        f'<img alt="{k}" src="data:image/png;base64,{v}" '
        f'style="display:block;width:1100px;height:{PLOT_HEIGHT_PX * rows_}px">'
        for k, v in plots(docs).items()
    )
    body = []
    for caption, head, rows_ in blocks(docs):
        if caption:
            body.append(f"<p>{html.escape(caption)}</p>")
        if not head:
            continue
        t = "<table><thead><tr>" + "".join(f"<th>{html.escape(c)}</th>" for c in head) + "</tr></thead><tbody>"
        t += "".join("<tr>" + "".join(f"<td>{html.escape(c.strip('`*'))}</td>" for c in r) + "</tr>" for r in rows_)
        body.append(t + "</tbody></table>")
    style = (
        "body{margin:0;font-family:sans-serif;font-size:13px}"
        f"header{{height:{PLOT_TOP_PX}px;box-sizing:border-box;padding:16px;font-size:20px;font-weight:bold}}"
        "main{padding:0 16px}table{border-collapse:collapse;margin:12px 0}"
        "td,th{border:1px solid #bbb;padding:3px 6px;text-align:left}th{background:#eee}"
    )
    return (
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
        f"<style>{style}</style></head><body><header>{html.escape(title)}</header>"
        f"<section id='plots'>{imgs}</section><main>{''.join(body)}</main></body></html>\n"
    )


def html_path_of(out: str) -> str:
    """The page's path in ``out``."""
    return os.path.join(out, "leaderboard.html")


def _globbed(paths: Sequence[str]) -> List[str]:
    """``paths`` for the command line the Markdown quotes: the files of a directory written as
    ``DIR/*.json`` where they are all of its ``.json`` files, in the order first given."""
    import glob

    out: List[str] = []
    given = set(paths)
    for p in paths:
        d = os.path.dirname(p)
        every = set(glob.glob(os.path.join(d, "*.json")))
        pattern = os.path.join(d, "*.json")
        if len(every) > 1 and every <= given:
            if pattern not in out:
                out.append(pattern)
        else:
            out.append(p)
    return out


def render(
    docs: Sequence[Dict[str, Any]],
    paths: Sequence[str],
    out: str,
    markdown_path: Optional[str] = None,
    trust: Sequence[str] = (),
) -> str:
    """The leaderboard's Markdown of checked ``docs`` (:func:`load` of ``paths``), opening with
    the ``pmet leaderboard`` command that makes it (``out``, ``markdown_path`` and ``trust`` as
    :func:`write` takes them): a pure function of the files, so a committed page can be checked
    against its committed results."""
    cmd = "pmet leaderboard " + " ".join(_globbed(paths)) + (f" --docs {markdown_path}" if markdown_path else "")
    cmd += f" --out {out}" if out != DEFAULT_OUT else ""
    cmd += "".join(f" --trust {t}" for t in trust)
    return (
        f"# {_title(docs)}\n\n"
        f"Generated by `{cmd}`; the page with the plots is `{html_path_of(out)}`. Pushes to goal count "
        "a miss as the budget; CIs are bootstraps over tables (trials), the difference from the greedy map "
        "paired table by table.\n\n" + markdown(docs)
    )


DEFAULT_OUT = "results/leaderboard"
"""Where ``pmet leaderboard`` writes ``leaderboard.md`` and ``leaderboard.html`` by default."""


def write(
    paths: Sequence[str], out: str = DEFAULT_OUT, markdown_path: Optional[str] = None, trust: Sequence[str] = ()
) -> Tuple[str, str]:
    """Write ``leaderboard.md`` and ``leaderboard.html`` of the results at ``paths`` into
    ``out`` (and the Markdown also to ``markdown_path``, e.g. ``docs/leaderboard.md``); returns
    both paths. Every file is checked (:func:`load`), with ``trust`` signed by a trusted key.
    The Markdown (:func:`render`) opens with the command that made it."""
    docs = load(paths, trust)
    os.makedirs(out, exist_ok=True)
    md = render(docs, paths, out, markdown_path, trust)
    md_path, html_path = os.path.join(out, "leaderboard.md"), html_path_of(out)
    files = [md_path] + ([markdown_path] if markdown_path else [])
    for p in files:
        with open(p, "w") as f:
            f.write(md)
    with open(html_path, "w") as f:
        f.write(page(docs))
    return md_path, html_path
