"""Suite-wide collection order: the longest test first, then the other slow tests.

pytest-xdist (``--dist loadgroup``) hands the tests to its two workers in collection order, a
group at a time. With the long simulations first, the many short tests fill in at the end and
both workers finish together; collected last, one long group keeps one worker busy while the
other waits. The envelope property test is the longest single test (minutes of one worker, half
the other's whole share) and goes first of all: collected in file order among the slow ones it
would start minutes in, and the other worker would sit idle for the end of the run. The order
of the tests within each kind is kept, and no test depends on another's order.
"""

from __future__ import annotations

import pytest

# the longest tests, started before everything else (longest first)
FIRST = ("tests/test_envelope_walks.py::",)


def _rank(item: pytest.Item) -> tuple[int, int]:
    first = next((i for i, p in enumerate(FIRST) if item.nodeid.startswith(p)), len(FIRST))
    return (item.get_closest_marker("slow") is None, first)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    items.sort(key=_rank)  # stable
