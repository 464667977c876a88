"""Shared fixtures. ``ray_local``: one local Ray runtime of 2 CPUs for the whole session (its
start-up costs seconds), for the tests of the ``ray`` extra; skipped where Ray is missing."""

import pytest


@pytest.fixture(scope="session")
def ray_local():
    pytest.importorskip("ray.util")  # not a bare directory named ray, such as Ray's /tmp/ray
    import ray

    if ray.is_initialized():
        ray.shutdown()
    ray.init(num_cpus=2, include_dashboard=False, logging_level="ERROR", log_to_driver=False)
    yield ray
    ray.shutdown()
