"""Ctrl-C and SIGTERM outside the run loop (which takes them over with
``runner.deferred_signals``): raised where the program is, so it unwinds and closes its
files, except inside a finalizer, where Python drops the exception ("Exception ignored
in ... __del__") and the signal would be lost. There it is noted in ``NOTED``, for the next
check to raise: the run loop's, or the CLI's at the end of the command."""

from __future__ import annotations

import signal

NOTED: list[int] = []  # signals that arrived inside a finalizer, not yet acted on
DEFERRED: list[list[int]] = []  # the pending list of runner.deferred_signals, while it runs


def waiting() -> bool:
    """Whether a Ctrl-C or SIGTERM has arrived and waits to be acted on (a wait that can
    be long, as on a writer child, should then end soon)."""
    return bool(NOTED) or bool(DEFERRED and DEFERRED[0])


class Terminated(KeyboardInterrupt):
    """SIGTERM, unwinding like Ctrl-C."""

    signum = signal.SIGTERM


def _in_finalizer(frame) -> bool:
    while frame is not None:
        if frame.f_code.co_name == "__del__":
            return True
        frame = frame.f_back
    return False


def raise_or_note(signum: int, frame) -> None:
    """The SIGINT and SIGTERM handler of the CLI."""
    if _in_finalizer(frame):
        NOTED.append(signum)
        return
    raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def as_exception(signum: int) -> KeyboardInterrupt:
    return Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()
