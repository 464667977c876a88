"""Every agent on every scenario in one protocol: a sweep, locally or on Ray."""

from __future__ import annotations

import os
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

from pmet._core import DEFAULT_MAX_PUSHES
from pmet.agents import agent_label
from pmet.errors import InvalidArgumentError
from pmet.evaluation.protocol import RunSpec, results_name
from pmet.evaluation.report import summary_table
from pmet.evaluation.results import write_document
from pmet.evaluation.runner import run_backend


def sweep(
    agents: Sequence[Union[str, Callable]],
    scenarios: Sequence[str] = ("peanut",),
    seeds: Sequence[int] = (0,),
    trials: int = 10,
    iterations: int = 10,
    max_pushes: int = DEFAULT_MAX_PUSHES,
    action_mode: str = "continuous",
    out: str = "results/sweep",
    backend: str = "ray",
    address: Optional[str] = None,
    workers: Optional[int] = None,
    progress: bool = True,
    sealing: Any = None,
    key: Any = None,
    signer: Any = None,
    push_angles: bool = False,
) -> List[Tuple[str, Dict[str, Any]]]:
    """Evaluate every agent on every scenario with every seed — with ``backend="ray"`` all their
    trials in one submission — and write one results file per run to ``out``
    (:func:`pmet.evaluation.results_name`: the file ``pmet eval`` writes for the same arguments,
    byte for byte) and the summary table ``out/summary.md`` (:func:`summary_table`). Returns
    (path, document) per run, agents outermost, then scenarios, then seeds. ``sealing``, ``key``
    and ``signer``: as :func:`pmet.evaluation.evaluate`'s; ``push_angles``: every run in
    ``PMETPushAngles-v0`` (the angled action; its files say ``push_angles: true`` and their
    names carry ``-angles`` after the action mode), default false."""

    for name, values in (("agents", agents), ("scenarios", scenarios), ("seeds", seeds)):
        if isinstance(values, (str, bytes)) or len(values) == 0:
            raise InvalidArgumentError(f"invalid argument `{name}` = {values!r}: must be a non-empty list")
    specs = [
        RunSpec(a, sc, trials, iterations, sd, max_pushes, action_mode, key, bool(push_angles))
        for a in agents
        for sc in scenarios
        for sd in seeds
    ]
    names = [
        results_name(
            agent_label(s.agent), s.scenario, trials, iterations, s.seed, max_pushes, action_mode, s.push_angles
        )
        for s in specs
    ]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InvalidArgumentError(f"invalid arguments: runs would write the same results file ({', '.join(dup)})")
    docs, _ = run_backend(backend, specs, address=address, workers=workers, progress=progress, sealing=sealing)
    if signer is not None:
        from pmet.evaluation.signing import sign_document

        docs = [sign_document(d, signer) for d in docs]
    return write_sweep(out, docs)


def write_sweep(out: str, docs: Sequence[Dict[str, Any]]) -> List[Tuple[str, Dict[str, Any]]]:
    """Write the results documents of a sweep to ``out`` (:func:`pmet.evaluation.results_name`
    each) and their :func:`summary_table` to ``out/summary.md``; returns (path, document) per
    run."""

    os.makedirs(out, exist_ok=True)
    paths = []
    for doc in docs:
        name = results_name(
            doc["agent"],
            doc["scenario"],
            doc["trials"],
            doc["iterations"],
            doc["seed"],
            doc["max_pushes"],
            doc["action_mode"],
            bool(doc.get("push_angles", False)),
        )
        path = os.path.join(out, name)
        write_document(doc, path)
        paths.append((path, doc))
    with open(os.path.join(out, "summary.md"), "w") as f:
        f.write(summary_table(docs))
    return paths
