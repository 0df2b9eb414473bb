"""Shared pytest configuration."""

from __future__ import annotations


def pytest_addoption(parser):
    parser.addoption(
        "--hil-port",
        action="store",
        default=None,
        metavar="PORT",
        help="also run the HIL conformance suite against a real board on this serial port",
    )


def pytest_configure(config):
    # The suite runs every command in its own process (or in-process): a warm planning server
    # the developer left running (`esaco serve`) must not answer the tests' commands. The
    # server's own tests (tests/unit/test_serve.py) start theirs and turn it on for it.
    import os

    os.environ["ESACO_SERVER"] = "off"
