"""Suite-wide collection order: the slow tests first.

pytest-xdist (``--dist loadgroup``) hands the tests to its two workers in collection order, a
group at a time. With the long simulations first, the many short tests fill in at the end and
both workers finish together; collected last, one long group kept one worker busy while the
other waited (9 min 55 s against about 8.5 min of work per worker). The order of the tests
within each kind is kept, and no test depends on another's order.
"""

from __future__ import annotations

import pytest


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)  # stable
