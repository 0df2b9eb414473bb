"""Shared helpers for the terminal app's tests: a copy of the paper scene, and a pilot runner."""

from __future__ import annotations

import asyncio
import shutil
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PAPER = REPO / "scenarios" / "paper-3-obstacles.toml"


@pytest.fixture
def paper_copy(tmp_path) -> Path:
    dst = tmp_path / "paper-3-obstacles.toml"
    shutil.copy(PAPER, dst)
    return dst


def run_async(coro) -> None:
    """Run one pilot test (no asyncio plugin needed)."""
    asyncio.run(coro)


def run_async_value(coro):
    """Run one pilot session and return what it returns."""
    return asyncio.run(coro)


async def wait_for(pilot, condition, timeout: float = 20.0, what: str = "condition") -> None:
    """Let the app run until `condition()` holds; fail with `what` after `timeout` seconds."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")
        await pilot.pause(0.05)
