"""Every test runs with its own user data directory (``DYNGRASP_DATA``), so no test reads
or writes the registrations and artifacts of the user running it."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True, scope="session")
def _user_data_directory(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setenv("DYNGRASP_DATA", str(tmp_path_factory.mktemp("user-data")))
    yield
    mp.undo()
