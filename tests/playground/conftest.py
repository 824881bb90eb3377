"""The playground API tests' fixtures: the app behind a test client, and a browser tab on it."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest


@pytest.fixture
def client() -> Iterator[Any]:
    """The app behind Starlette's test client (imported here: the browser tests do not need it)."""
    from playground_helpers import TestClient

    from apprenticeship.playground import create_app

    with TestClient(create_app()) as test_client:
        yield test_client


@pytest.fixture
def tab(client: Any) -> Any:
    """One browser tab (its own session) on ``client``."""
    from playground_helpers import Tab

    return Tab(client)
