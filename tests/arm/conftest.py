"""The arm tests keep their on-disk mask cache in one temporary folder per session."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session", autouse=True)
def _arm_cache(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setenv("ESACO_CACHE", str(tmp_path_factory.mktemp("esaco-cache")))
    yield
    mp.undo()
