"""A signal that lands inside a finalizer (Python drops exceptions raised in ``__del__``)
or an import (the importing code may turn it into another error, or go on without the
module) is not lost: it is noted, and the CLI's next check or the run loop's acts on it."""

from __future__ import annotations

import signal
import sys

import pytest

from orchestrator.run import signals
from orchestrator.run.runner import deferred_signals


@pytest.fixture(autouse=True)
def clean():
    signals.NOTED.clear()
    yield
    signals.NOTED.clear()


def test_outside_a_finalizer_the_signal_raises_where_the_program_is():
    with pytest.raises(signals.Terminated):
        signals.raise_or_note(signal.SIGTERM, sys._getframe())
    with pytest.raises(KeyboardInterrupt):
        signals.raise_or_note(signal.SIGINT, sys._getframe())
    assert signals.NOTED == []


class Finalized:
    def __del__(self):
        def deeper():  # the handler runs in a frame below __del__
            signals.raise_or_note(signal.SIGTERM, sys._getframe())
        deeper()


def test_inside_a_finalizer_it_is_noted_and_the_run_loop_takes_it():
    obj = Finalized()
    del obj  # __del__ runs now; an exception there would be printed and dropped
    assert signals.NOTED == [signal.SIGTERM]
    with deferred_signals() as pending:
        assert pending == [signal.SIGTERM]
    assert signals.NOTED == []


def test_inside_an_import_it_is_noted_and_raised_at_the_next_check(tmp_path, monkeypatch):
    (tmp_path / "signalled_module.py").write_text(
        "import signal, sys\n"
        "from orchestrator.run import signals\n"
        "signals.raise_or_note(signal.SIGINT, sys._getframe())\n"
        "IMPORTED = True\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import signalled_module  # noqa: F401 - the import finishes: nothing raised inside it

    assert signalled_module.IMPORTED
    assert signals.NOTED == [signal.SIGINT]
    with pytest.raises(KeyboardInterrupt):
        signals.raise_noted()
    assert signals.NOTED == []
    signals.raise_noted()  # nothing noted: nothing raised


def test_the_cli_acts_on_a_noted_signal_at_the_end_of_a_command(capsys):
    """A command during which a signal was only noted (no run loop took it) ends as if
    it had been interrupted there: exit 143 for SIGTERM, one line on stderr."""
    from orchestrator.cli import EXIT_TERMINATED, main

    if signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        pytest.skip("SIGTERM has a handler here: the CLI leaves it alone")
    signals.NOTED.append(signal.SIGTERM)
    assert main(["validate", "paper_circle"]) == EXIT_TERMINATED
    assert capsys.readouterr().err.strip() == "terminated"
    assert signals.NOTED == []
