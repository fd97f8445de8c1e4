"""`pytest cosim/scenarios/` collects the contrast scenarios too (cosim.testing.pytest_plugin):
they are meant to fail (the naive coupling diverges at the first touch), so here they are
strict expected failures, failing on their bounds: should one ever pass, pytest says so."""
from pathlib import Path

import pytest

_HERE = Path(__file__).resolve().parent


def pytest_collection_modifyitems(items):
    from cosim.testing.pytest_plugin import ScenarioFailed, ScenarioItem
    for item in items:
        if isinstance(item, ScenarioItem) and Path(item.path).resolve().parent == _HERE:
            item.add_marker(pytest.mark.xfail(
                strict=True, raises=ScenarioFailed,
                reason="contrast: the naive coupling diverges by design"))
