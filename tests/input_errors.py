"""The check every hardening test makes of a command given bad input."""

from __future__ import annotations

import subprocess


def assert_input_error(proc: subprocess.CompletedProcess, *words: str) -> None:
    """Exit 2, one message (``error: ...``) naming each of ``words``, and no traceback."""
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.stderr.startswith("error: "), proc.stderr
    for w in words:
        assert w in proc.stderr, (w, proc.stderr)
