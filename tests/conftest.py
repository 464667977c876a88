"""Shared fixtures and the CI's rule on skips.

``ray_local``: one local Ray runtime of 2 CPUs for the whole session (its start-up costs
seconds), for the tests of the ``ray`` extra; skipped where Ray is missing.

**Skips in CI** (``PMET_SKIPS``, set by ``.ci/run``; unset, any skip stays a skip). A test
skips where what it needs is missing, and CI must not pass because of that:

- ``PMET_SKIPS=extras``: the README's test command in a venv with the ``test`` extra only. A
  test of a file in :data:`EXTRA_TESTS` may skip (its extra is not installed there); any other
  skip is a failure, so a test that imports a package the command does not install fails CI.
- ``PMET_SKIPS=none``: the extras' venvs, each holding one extra's install. Every skip is a
  failure: a test that needs a package its extra lacks fails CI.

A skip whose reason starts with :data:`MACHINE` is never a failure: what it needs is installed,
but this machine cannot do it (bubblewrap without user namespaces, say).
"""

import os

import pytest

EXTRA_TESTS = {
    "test_rl.py": "rl",
    "test_ray.py": "ray",
    "test_rllib.py": "ray",
    "test_minari.py": "minari",
}
"""The test files of the optional extras, by file name: the extra whose venv runs them."""

MACHINE = "not on this machine: "
"""The start of a skip's reason that is about the machine, not a missing package."""


def _skip_is_failure(path: str) -> bool:
    mode = os.environ.get("PMET_SKIPS")
    if mode == "none":
        return True
    if mode == "extras":
        return os.path.basename(str(path)) not in EXTRA_TESTS
    return False


def _fail(report, where: str) -> None:
    reason = report.longrepr[-1] if isinstance(report.longrepr, tuple) else str(report.longrepr)
    report.outcome = "failed"
    report.longrepr = (
        f"{where} skipped ({reason}), and PMET_SKIPS={os.environ.get('PMET_SKIPS')} makes a skip a failure: "
        "CI must install what this test needs (see tests/conftest.py)"
    )


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if report.skipped and not hasattr(report, "wasxfail") and _skip_is_failure(item.fspath):
        reason = report.longrepr[-1] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        if not str(reason).removeprefix("Skipped: ").startswith(MACHINE):
            _fail(report, item.nodeid)


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    outcome = yield
    report = outcome.get_result()
    if report.skipped and _skip_is_failure(getattr(collector, "fspath", "")):
        _fail(report, collector.nodeid)


@pytest.fixture(scope="session")
def ray_local():
    pytest.importorskip("ray.util")  # not a bare directory named ray, such as Ray's /tmp/ray
    import ray

    if ray.is_initialized():
        ray.shutdown()
    ray.init(num_cpus=2, include_dashboard=False, logging_level="ERROR", log_to_driver=False)
    yield ray
    ray.shutdown()
