"""Seeded evaluation of any agent on ``PMETPush-v0`` in the paper's protocol, and the results
documents it writes.

- :mod:`~pmet.evaluation.protocol`: trial seeds, the ladder, the checks, :class:`RunSpec`,
  the backends;
- :mod:`~pmet.evaluation.results`: the results document and its summary (schema 3);
- :mod:`~pmet.evaluation.stats` and :mod:`~pmet.evaluation.compare`: bootstrap CIs over
  trials, paired differences;
- :mod:`~pmet.evaluation.report`: the console and Markdown tables;
- :mod:`~pmet.evaluation.runner`: :func:`run_trial`, :func:`evaluate` and the local backend
  (the Ray backend is :mod:`pmet.scale.ray`, reached by its entry-point string);
- :mod:`~pmet.evaluation.sweep`: every agent on every scenario.
"""

from pmet.agents.registry import AgentSpecError, ResolvedAgent, make_agent, resolve_agent
from pmet.evaluation.compare import ladder_difference, paired_difference
from pmet.evaluation.protocol import (
    BACKENDS,
    LADDER_MM,
    SCHEMA_VERSION,
    RunSpec,
    check_protocol,
    check_trained_seeds,
    results_name,
    trial_seed,
)
from pmet.evaluation.report import markdown_table, print_ladder, print_table, seeds_table, summary_table
from pmet.evaluation.results import (
    document,
    ladder_record,
    pushes_to_goal,
    results_document,
    summarize,
    upgrade,
    write_document,
)
from pmet.evaluation.runner import agent_context, evaluate, run_backend, run_trial
from pmet.evaluation.stats import bootstrap_ci, per_trial
from pmet.evaluation.sweep import sweep, write_sweep

__all__ = [
    "evaluate",
    "run_trial",
    "run_backend",
    "agent_context",
    "make_agent",
    "resolve_agent",
    "ResolvedAgent",
    "AgentSpecError",
    "RunSpec",
    "pushes_to_goal",
    "upgrade",
    "bootstrap_ci",
    "per_trial",
    "summarize",
    "paired_difference",
    "ladder_difference",
    "print_table",
    "print_ladder",
    "markdown_table",
    "seeds_table",
    "summary_table",
    "results_name",
    "trial_seed",
    "ladder_record",
    "results_document",
    "document",
    "write_document",
    "check_protocol",
    "check_trained_seeds",
    "sweep",
    "write_sweep",
    "BACKENDS",
    "LADDER_MM",
    "SCHEMA_VERSION",
]
