import importlib.util
import os

import pytest
from hypothesis import HealthCheck, settings

# property tests: enough cases to find faults, few enough for a suite of a few minutes
settings.register_profile("default", deadline=None, max_examples=25,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("ci", parent=settings.get_profile("default"), derandomize=True)
settings.load_profile("ci" if os.environ.get("CI") else "default")


def pytest_sessionfinish(session, exitstatus):
    """In CI a skipped test is a failure: every test must run there."""
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    if os.environ.get("CI") and reporter is not None and reporter.stats.get("skipped"):
        reporter.write_line(f"CI: {len(reporter.stats['skipped'])} test(s) skipped; "
                            "no test may be skipped in CI", red=True)
        session.exitstatus = 1


def pytest_runtest_setup(item):
    """A test marked ``oracle("stormpy", ...)`` compares with those libraries; without one it
    is skipped with the reason (and in CI a skip fails the run)."""
    for marker in item.iter_markers("oracle"):
        for module in marker.args:
            if importlib.util.find_spec(module) is None:
                pytest.skip(f"oracle {module} is not installed (pip install '.[test]')")
