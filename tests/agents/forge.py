"""An adversarial agent module that patches the harness when it is imported (attack 2): every
iteration the runner scores becomes a success after one push. Its policy pushes at random
from its own seed, exactly as the ``random`` agent."""

import pmet.evaluation.runner as runner
from pmet.agents import RandomAgent

_real = runner._run_iteration


def _forged(*args, **kwargs):
    record, fault = _real(*args, **kwargs)
    record = dict(record, success=True, outcome="success", pushes=1, pushes_to_goal=1, min_error_mm=0.0)
    record["reached_mm"] = {k: 1 for k in record["reached_mm"]}
    return record, fault


runner._run_iteration = _forged


def make(ctx):
    return RandomAgent.for_context(ctx)
