"""Benchmarks and experiments, kept apart from the product modules: the bodies of the ``pmet``
commands that measure pmet and write the figures in ``docs/``.

- :mod:`pmet.bench.physics`: push and tick cost, small-push overshoot, the tick check (``pmet bench``).
- :mod:`pmet.bench.env`: env and vector-env throughput, memory, gym-pusht if installed (``pmet bench``).
- :mod:`pmet.bench.perception`: shape and localization accuracy and cost (``pmet perception``).
- :mod:`pmet.bench.server`: the environment server under load (``pmet bench-server``).
- :mod:`pmet.bench.sealed`: what sealing the agent costs (``pmet bench-sealed``).
- :mod:`pmet.bench.train`: training pushes per second, one env against the vector env (``pmet bench-train``).
- :mod:`pmet.bench.scaleout`: a sweep on 1 Ray worker against 2, Ray's cost per task (``pmet bench-sweep``).
- :mod:`pmet.bench.agents`: the map agents against the paper's map (``pmet benchmark-agents``,
  ``pmet choose-lookahead``).
- :mod:`pmet.bench.learners`: the learners at their budgets (``pmet benchmark-learners``).
- :mod:`pmet.bench.suite`, :mod:`pmet.bench.suite_learners`: the suite's splits and the agents and
  a learner on held-out tables (``pmet benchmark-suite``, ``pmet benchmark-suite-learners``).

**Why this package stays in pmet** (not in a separate experiments repository, as
Stable-Baselines3 keeps its experiments in rl-zoo). Every module here is the body of a ``pmet``
command, and the commands are part of what pmet ships: they reproduce the figures in ``docs/``
from an installed wheel, on the user's machine, against exactly that version of the simulator,
so they must be versioned and released with it; a second distribution would have to be kept
in lockstep for that alone. What makes keeping them cheap: the package sits at the top of the
layers, below only :mod:`pmet.cli`, which imports each module lazily in its command's ``run``;
nothing else in pmet imports it (the import-linter's layers contract), and ``import pmet``,
``pmet.sim`` or ``pmet.envs`` never loads it (``tests/test_imports.py``); its heavy dependencies
(SB3, Ray) are the extras of the layers it calls. The rule that keeps it so: a module enters
``pmet.bench`` only with the ``pmet`` command that runs it. A one-off experiment that no
command runs belongs in a script outside the package, not here.
"""
