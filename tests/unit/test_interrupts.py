"""Ctrl-C is never lost: a KeyboardInterrupt that lands inside a C extension's callback (python-
fcl's distance callback prints "Exception ignored" and carries on) still stops the command, at
the colony's next block or after the run it came in (esaco_tui/cli_common.py)."""

from __future__ import annotations

import os
import signal
import time

import pytest

from esaco_tui import cli_common
from tests.unit.test_cli import PAPER


def _swallowed_ctrl_c() -> None:
    """Ctrl-C arriving where an extension's callback swallows it."""
    try:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.2)  # the handler runs here
    except KeyboardInterrupt:
        pass  # what python-fcl's callback does with it


def test_a_swallowed_ctrl_c_is_remembered_for_the_command_and_forgotten_after():
    before = signal.getsignal(signal.SIGINT)
    with cli_common.interrupts_kept():
        assert not cli_common.interrupted()
        _swallowed_ctrl_c()
        assert cli_common.interrupted()
        with pytest.raises(KeyboardInterrupt):
            cli_common.check_interrupted()
    assert signal.getsignal(signal.SIGINT) is before
    with cli_common.interrupts_kept():  # the next command starts afresh
        assert not cli_common.interrupted()


def test_a_process_that_ignores_ctrl_c_keeps_ignoring_it():
    before = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with cli_common.interrupts_kept():
            assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)
            assert not cli_common.interrupted()
    finally:
        signal.signal(signal.SIGINT, before)


def test_esaco_plan_stops_on_a_ctrl_c_that_the_arm_stage_swallowed(monkeypatch, capsys):
    """The first run's arm stage gets Ctrl-C and swallows it: the command still ends after that
    run, exit 130, 'esaco: interrupted', and does not go on to the other 49 runs."""
    from core.arm import pipeline as arm_pipeline
    from esaco_tui.cli import main

    real = arm_pipeline.follow_result
    calls = []

    def follow_result(*a, **k):
        calls.append(1)
        if len(calls) == 1:
            _swallowed_ctrl_c()
        return real(*a, **k)

    monkeypatch.setattr(arm_pipeline, "follow_result", follow_result)
    code = main(["plan", str(PAPER), "--runs", "50", "--json"])
    captured = capsys.readouterr()
    assert code == 130, captured.err
    assert captured.err.strip().splitlines()[-1] == "esaco: interrupted"
    assert len(calls) == 1 and captured.out.count("\n") == 0  # the interrupted run is not printed


def test_esaco_bench_in_this_process_stops_on_a_ctrl_c_that_a_run_swallowed(
    monkeypatch, capsys, tmp_path
):
    from core.experiments import runner
    from esaco_tui.cli import main

    real = runner.run_task
    calls = []

    def run_task(task):
        calls.append(1)
        if len(calls) == 1:
            _swallowed_ctrl_c()
        return real(task)

    monkeypatch.setattr(runner, "run_task", run_task)
    code = main(["bench", "--quick", "--workers", "0", "--no-plots", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 130, err
    assert err.strip().splitlines()[-1] == "esaco: interrupted" and len(calls) == 1
