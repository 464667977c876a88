"""Rendering results documents: the console tables and the Markdown tables of the docs."""

from __future__ import annotations

from typing import Any, Dict, Sequence

from pmet.evaluation.results import upgrade


def print_table(doc: Dict[str, Any]) -> None:
    doc = upgrade(doc)
    s = doc["summary"]
    lane = " (privileged: sees the ground truth)" if doc.get("privileged") else ""
    print(
        f"{doc['agent']}{lane} on {doc['scenario']}: {doc['trials']} trials × {doc['iterations']} iterations, "
        f"seed {doc['seed']}, budget {doc['max_pushes']} pushes"
    )
    print(f"{'iteration':>9} {'pushes to goal':>14} {'95% CI':>15} {'success':>8}")
    for p in s["per_iteration"]:
        print(
            f"{p['iteration']:>9} {p['pushes_to_goal']:>14.2f} {p['ci95'][0]:>7.2f}–{p['ci95'][1]:<7.2f}"
            f" {p['success_rate']:>8.0%}"
        )
    lo, hi = s["pushes_to_goal_ci95"]
    print(f"{'all':>9} {s['pushes_to_goal']:>14.2f} {lo:>7.2f}–{hi:<7.2f} {s['success_rate']:>8.0%}")
    print(f"(a miss counts as the budget; pushes made per iteration: {s['pushes_made']:.2f})")
    print_ladder(doc)
    if "suite" in doc:
        print_families(doc)


def print_families(doc: Dict[str, Any]) -> None:
    """The per-family figures of a suite evaluation."""
    su = doc["suite"]
    print(f"per family (suite v{su['version']}, split {su['split']}, tables 0..{su['tables'] - 1}):")
    print(f"{'family':>9} {'tables':>6} {'pushes to goal':>14} {'95% CI':>15} {'1 mm':>6} {'10 mm':>6}")
    for name, f in doc["summary"]["families"].items():
        lo, hi = f["pushes_to_goal_ci95"]
        print(
            f"{name:>9} {f['tables']:>6} {f['pushes_to_goal']:>14.2f} {lo:>7.2f}–{hi:<7.2f}"
            f" {f['success_rate']['1']:>6.0%} {f['success_rate']['10']:>6.0%}"
        )


def print_ladder(doc: Dict[str, Any]) -> None:
    """The tolerance ladder of a results document."""
    lad = upgrade(doc)["summary"]["ladder"]
    print("tolerance ladder (ground truth: every control point within the tolerance of its goal):")
    print(f"{'tolerance':>9} {'reached':>8} {'95% CI':>13} {'pushes to reach':>16}")
    for r in lad["rungs"]:
        print(
            f"{r['tolerance_mm']:>6} mm {r['success_rate']:>8.0%} {r['ci95'][0]:>6.0%}–{r['ci95'][1]:<6.0%}"
            f" {r['pushes_to_reach']:>16.2f}"
        )
    o, e, f = lad["outcomes"], lad["min_error_mm"], lad["final_error_mm"]
    print(
        f"smallest error, mm: median {e['median']:.1f} ({e['q25']:.1f}–{e['q75']:.1f}); final error: median "
        f"{f['median']:.1f} ({f['q25']:.1f}–{f['q75']:.1f}); ended by success {o['success']}, failure "
        f"{o['failure']}, truncation {o['truncation']}"
    )


def summary_table(docs: Sequence[Dict[str, Any]]) -> str:
    """A Markdown table of results documents, one row a run: agent, scenario, seed, protocol,
    mean pushes to goal (a miss counts as the budget) with its 95 % CI, each rung's success
    rate, the median smallest error, and the share of iterations ended by failure; an angled
    run (``PMETPushAngles-v0``) says so after its agent; privileged runs (given the ground
    truth) apart, below the others. A pure function of the documents."""
    from pmet.evaluation.protocol import LADDER_MM

    head = (
        "| agent | scenario | seed | trials × iterations | pushes to goal (95% CI) | "
        + " | ".join(f"≤ {t} mm" for t in LADDER_MM)
        + " | smallest error, mm (median) | ended by failure |"
    )
    lines = [head, "|---" * (7 + len(LADDER_MM)) + "|"]
    for d in sorted(docs, key=lambda d: bool(d.get("privileged"))):
        s = d["summary"]
        lad = s["ladder"]
        rungs = {x["tolerance_mm"]: x for x in lad["rungs"]}
        fails = lad["outcomes"]["failure"] / max(1, sum(lad["outcomes"].values()))
        lo, hi = s["pushes_to_goal_ci95"]
        name = (
            d["agent"]
            + (" (angled)" if d.get("push_angles") else "")
            + (" (privileged)" if d.get("privileged") else "")
        )
        lines.append(
            f"| {name} | {d['scenario']} | {d['seed']} | {d['trials']} × {d['iterations']} "
            f"| {s['pushes_to_goal']:.1f} ({lo:.1f}–{hi:.1f}) | "
            + " | ".join(f"{rungs[t]['success_rate']:.0%}" for t in LADDER_MM)
            + f" | {lad['min_error_mm']['median']:.1f} | {fails:.0%} |"
        )
    return "\n".join(lines) + "\n"


def seeds_table(doc: Dict[str, Any]) -> str:
    """The Markdown table of a several-seed :func:`benchmark_learners` document: per run and
    budget, the mean over the training seeds and their range (min–max) of pushes to goal, each
    rung's success rate and pushes to 5 mm, and the per-seed pushes to goal; privileged runs
    apart, below the others."""
    from pmet.evaluation.protocol import LADDER_MM

    lines = [
        "| agent (seeds) | pushes to goal, mean (min–max) | "
        + " | ".join(f"≤ {t} mm" for t in LADDER_MM)
        + " | pushes to 5 mm | ended by failure, mean (min–max) | per seed: pushes to goal |",
        "|---" * (5 + len(LADDER_MM)) + "|",
    ]
    apart = False
    for name, a in sorted(doc.get("aggregates", {}).items(), key=lambda kv: bool(kv[1].get("privileged"))):
        if a.get("privileged") and not apart:
            lines.append("| *privileged: given the ground truth* |" + " |" * (4 + len(LADDER_MM)))
            apart = True
        g = a["pushes_to_goal"]
        cells = [
            f"{a['success_rate'][str(t)]['mean']:.0%} ({a['success_rate'][str(t)]['min']:.0%}–"
            f"{a['success_rate'][str(t)]['max']:.0%})"
            for t in LADDER_MM
        ]
        p5, f = a["pushes_to_5mm"], a["ended_by_failure"]
        lines.append(
            f"| {name} ({len(a['members'])}) | {g['mean']:.1f} ({g['min']:.1f}–{g['max']:.1f}) | "
            + " | ".join(cells)
            + f" | {p5['mean']:.1f} ({p5['min']:.1f}–{p5['max']:.1f}) | {f['mean']:.0%} ({f['min']:.0%}–{f['max']:.0%}) | "
            + ", ".join(f"{v:.1f}" for v in g["per_seed"])
            + " |"
        )
    return "\n".join(lines)


def markdown_table(doc: Dict[str, Any]) -> str:
    """The docs' table from a :func:`benchmark_learners` document: per agent, the mean pushes
    to goal (1 mm; a miss counts as the budget) with its 95% CI, each rung's success rate with
    its CI, the pushes to 5 mm (counted the same way), the median smallest and final errors,
    and the share of iterations ended by failure. Privileged agents (given the ground truth)
    are ranked apart, below the others."""
    from pmet.evaluation.protocol import LADDER_MM

    head = (
        "| agent | pushes to goal (95% CI) | "
        + " | ".join(f"≤ {t} mm" for t in LADDER_MM)
        + " | pushes to 5 mm | error, mm: smallest / final (median) | ended by failure |"
    )
    lines = [head, "|---" * (5 + len(LADDER_MM)) + "|"]
    results = sorted(doc["results"].items(), key=lambda kv: bool(kv[1].get("privileged")))
    apart = False
    for name, r in results:
        if r.get("privileged") and not apart:
            lines.append("| *privileged: given the ground truth* |" + " |" * (4 + len(LADDER_MM)))
            apart = True
        s = r["summary"]
        lad = s["ladder"]
        rungs = {x["tolerance_mm"]: x for x in lad["rungs"]}
        cells = [
            f"{rungs[t]['success_rate']:.0%} ({rungs[t]['ci95'][0]:.0%}–{rungs[t]['ci95'][1]:.0%})" for t in LADDER_MM
        ]
        fails = lad["outcomes"]["failure"] / max(1, sum(lad["outcomes"].values()))
        lo, hi = s["pushes_to_goal_ci95"]
        lines.append(
            f"| {name} | {s['pushes_to_goal']:.1f} ({lo:.1f}–{hi:.1f}) | "
            + " | ".join(cells)
            + f" | {rungs[5]['pushes_to_reach']:.1f} "
            f"| {lad['min_error_mm']['median']:.1f} / {lad['final_error_mm']['median']:.1f} | {fails:.0%} |"
        )
    return "\n".join(lines)
