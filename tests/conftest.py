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
