"""``pmet benchmark-suite``: what the suite's splits hold (families, redraw rates, shape
measures over their first tables) and the first table of agents on held-out splits, one trial
per table (docs/suite.md).
"""

from __future__ import annotations

import json
import os
from typing import Any, Dict, List, Sequence

import numpy as np

from pmet.evaluation.protocol import results_name
from pmet.evaluation.report import markdown_table
from pmet.evaluation.results import write_document
from pmet.evaluation.runner import evaluate
from pmet.suite import INFO, VERSION, table

REDRAW_REASONS = ("invalid", "round", "out_of_family", "acquisition")


def split_stats(split: str, tables: int) -> Dict[str, Any]:
    """What the first ``tables`` tables of ``split`` hold: the families (counts), the support
    kinds, the redraws per reason (total and per table), and the range of each shape measure,
    size and mass."""
    ts = [table(split, i) for i in range(tables)]
    fams: Dict[str, int] = {}
    supports: Dict[str, int] = {}
    for t in ts:
        fams[t["family"]] = fams.get(t["family"], 0) + 1
        regions = t["scenario"]["object"]["support"]["regions"]
        feet = sum(r["label"].startswith("foot") for r in regions)
        kind = ("footprint" if feet == 0 else f"{feet} feet") + (
            " + sticky patch" if any(r["label"] == "sticky patch" for r in regions) else ""
        )
        supports[kind] = supports.get(kind, 0) + 1
    redraws = {r: sum(t["redraws"][r] for t in ts) for r in REDRAW_REASONS}
    ranges = {}
    for key in ("concavity", "moment_spread", "size", "area"):
        v = np.array([t["measures"][key] for t in ts])
        ranges[key] = [round(float(v.min()), 4), round(float(v.max()), 4)]
    mass = np.array([t["scenario"]["object"]["mass"] for t in ts])
    ranges["mass"] = [round(float(mass.min()), 4), round(float(mass.max()), 4)]
    return {
        "split": split,
        "tables": tables,
        "families": dict(sorted(fams.items())),
        "supports": dict(sorted(supports.items())),
        "redraws": redraws,
        "redraws_per_table": round(sum(redraws.values()) / tables, 4),
        "tables_redrawn": sum(any(t["redraws"][r] for r in REDRAW_REASONS) for t in ts),
        "ranges": ranges,
    }


def stats_table(stats: Sequence[Dict[str, Any]]) -> str:
    """A Markdown table of :func:`split_stats` results, one row a split."""
    head = "| split | tables | families | redraws per table (invalid / round / out of family / acquisition) | concavity | moment spread | size, mm |"
    lines = [head, "|---|---|---|---|---|---|---|"]
    for s in stats:
        fam = ", ".join(f"{k} {v}" for k, v in s["families"].items())
        r = s["redraws"]
        per = " / ".join(f"{r[k] / s['tables']:.2f}" for k in REDRAW_REASONS)
        c, m, z = s["ranges"]["concavity"], s["ranges"]["moment_spread"], s["ranges"]["size"]
        lines.append(
            f"| {s['split']} | {s['tables']} | {fam} | {s['redraws_per_table']:.2f} ({per}) | {c[0]:.3f}–{c[1]:.3f} | "
            f"{m[0]:.3f}–{m[1]:.3f} | {z[0] * 1e3:.0f}–{z[1] * 1e3:.0f} |"
        )
    return "\n".join(lines)


def family_table(docs: Sequence[Dict[str, Any]]) -> str:
    """A Markdown table of suite results per agent, split and family: tables, pushes to goal
    (95 % CI over the family's tables), and the 1 mm and 10 mm success rates."""
    lines = [
        "| agent | split | family | tables | pushes to goal (95 % CI) | 1 mm | 10 mm |",
        "|---|---|---|---|---|---|---|",
    ]
    for d in docs:
        for name, f in d["summary"]["families"].items():
            lo, hi = f["pushes_to_goal_ci95"]
            lines.append(
                f"| {d['agent']} | {d['suite']['split']} | {name} | {f['tables']} | {f['pushes_to_goal']:.2f} "
                f"({lo:.2f}–{hi:.2f}) | {f['success_rate']['1']:.0%} | {f['success_rate']['10']:.0%} |"
            )
    return "\n".join(lines)


def main(
    agents: Sequence[str] = ("manipulation_map", "manipulation_map_lookahead"),
    splits: Sequence[str] = ("test", "test-novel"),
    tables: int = 100,
    iterations: int = 10,
    seed: int = 0,
    stats_tables: int = 200,
    out: str = "results/suite",
    progress: bool = True,
) -> int:
    """Print and write (``suite.json``, ``suite.md`` and one results file per run in ``out``)
    the splits' statistics over their first ``stats_tables`` tables and each agent's results on
    each split's first ``tables`` tables (one trial of ``iterations`` each, seed ``seed``)."""
    os.makedirs(out, exist_ok=True)
    stats = [split_stats(s, stats_tables) for s in INFO["splits"]] if stats_tables else []
    docs: List[Dict[str, Any]] = []
    for split in splits if tables else ():
        for agent in agents:
            doc = evaluate(agent, f"suite:{split}", tables, iterations, seed, progress=progress)
            doc = {k: v for k, v in doc.items() if k not in ("wall_time", "final_map", "final_control_points")}
            name = results_name(doc["agent"], f"suite:{split}", tables, iterations, seed)
            write_document(doc, os.path.join(out, name))
            docs.append(doc)
    text = [f"suite v{VERSION}"]
    if stats:
        text += [f"\nthe first {stats_tables} tables of each split:", stats_table(stats)]
    if docs:
        text += [
            f"\nagents, one trial of {iterations} iterations on each of the first {tables} tables, seed {seed}:",
            markdown_table({"results": {f"{d['agent']} on {d['suite']['split']}": d for d in docs}}),
            "\nper family:",
            family_table(docs),
        ]
    report = "\n".join(text) + "\n"
    print(report, end="")
    with open(os.path.join(out, "suite.md"), "w") as f:
        f.write(report)
    with open(os.path.join(out, "suite.json"), "w") as f:
        summary = [
            {k: d[k] for k in ("agent", "scenario", "suite", "trials", "iterations", "seed")}
            | {
                "pushes_to_goal": d["summary"]["pushes_to_goal"],
                "pushes_to_goal_ci95": d["summary"]["pushes_to_goal_ci95"],
                "families": d["summary"]["families"],
            }
            for d in docs
        ]
        json.dump({"suite_version": VERSION, "stats": stats, "agents": summary}, f, indent=1, sort_keys=True)
        f.write("\n")
    return 0
