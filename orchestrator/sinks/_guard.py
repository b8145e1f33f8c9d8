"""Critical sections for sink writes: a signal that arrives inside one is handled right
after it, so a close on SIGTERM/Ctrl-C never interleaves with a half-done write."""

from __future__ import annotations

from collections.abc import Callable
from contextlib import contextmanager

_depth = 0
_pending: int | None = None
_handler: Callable[[int, object], None] | None = None


def in_critical() -> bool:
    return _depth > 0


def defer(signum: int, handler: Callable[[int, object], None]) -> None:
    global _pending, _handler
    _pending, _handler = signum, handler


@contextmanager
def critical():
    global _depth, _pending
    _depth += 1
    try:
        yield
    finally:
        _depth -= 1
        if _depth == 0 and _pending is not None:
            signum, handler = _pending, _handler
            _pending = None
            handler(signum, None)
