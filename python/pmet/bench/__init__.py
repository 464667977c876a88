"""Benchmarks and experiments, kept apart from the product modules: what ``pmet bench``,
``pmet perception``, ``pmet bench-server``, ``pmet bench-train`` and ``pmet bench-sweep`` run.

- :mod:`pmet.bench.physics`: push and tick cost, small-push overshoot, the tick check.
- :mod:`pmet.bench.env`: env and vector-env throughput, memory, gym-pusht if installed.
- :mod:`pmet.bench.perception`: shape and localization accuracy and cost.
- :mod:`pmet.bench.server`: the environment server under load.
- :mod:`pmet.bench.train`: training pushes per second, one env against the vector env.
- :mod:`pmet.bench.scaleout`: a sweep on 1 Ray worker against 2, Ray's cost per task.
"""
