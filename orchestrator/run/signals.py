"""Ctrl-C and SIGTERM outside the run loop (which takes them over with
``runner.deferred_signals``): raised where the program is, so it unwinds and closes its
files, except where the exception would be lost or mangled:

- inside a finalizer, where Python drops it ("Exception ignored in ... __del__");
- inside an import, where the importing code may turn it into another error (numpy's C
  core reports ``ImportError: PyCapsule_Import could not import module "datetime"``) or
  take it for a missing module and go on without it.

There it is noted in ``NOTED``, for the next check to raise: the CLI's once its own imports
are done (:func:`raise_noted`), the run loop's, or the CLI's at the end of the command."""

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


def _in_finalizer_or_import(frame) -> bool:
    while frame is not None:
        code = frame.f_code
        if code.co_name == "__del__" or code.co_filename.startswith("<frozen importlib."):
            return True
        frame = frame.f_back
    return False


def raise_or_note(signum: int, frame) -> None:
    """The SIGINT and SIGTERM handler of the CLI."""
    if _in_finalizer_or_import(frame):
        NOTED.append(signum)
        return
    raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def raise_noted() -> None:
    """Raise the first signal noted and not yet acted on, if any (the others go with it)."""
    if NOTED:
        signum = NOTED[0]
        NOTED.clear()
        raise as_exception(signum)


def as_exception(signum: int) -> KeyboardInterrupt:
    return Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()
