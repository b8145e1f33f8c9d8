"""The serialized FMU state of our pythonfmu FMUs: JSON in a versioned layout, no pickle.

A serialized state may come from a file someone else wrote, so reading it must not run
code: the bytes are ``MAGIC`` then UTF-8 JSON in which every value is a JSON number,
string, boolean or null, or a one-key object tagging a container::

    {"d": [[key, value], ...]}          dict (keys encoded as values)
    {"l": [...]}, {"t": [...]}          list, tuple
    {"a": [dtype, shape, base64]}       numpy array of bool, int, uint or float
    {"s": [dtype, base64]}              numpy scalar of those kinds

Floats go through ``repr`` (JSON writes the shortest round-trip form, NaN and Infinity
included), so a state restores bit for bit. Anything else is refused with ``StateError``.
"""

from __future__ import annotations

import base64
import json
from typing import Any

import numpy as np

MAGIC = b"znn-cosim state 1\n"
_KINDS = "biuf"  # numpy dtype kinds a state may hold
_DEPTH = 64      # nesting a state may have


class StateError(ValueError):
    """Bytes that are not a serialized state of this layout, or a value it cannot hold."""


def _enc(v: Any, depth: int = 0) -> Any:
    if depth > _DEPTH:
        raise StateError("the state is nested too deeply")
    if v is None or isinstance(v, bool | int | float | str):
        return v
    if isinstance(v, np.ndarray):
        if v.dtype.kind not in _KINDS:
            raise StateError(f"cannot serialise an array of dtype {v.dtype}")
        a = np.ascontiguousarray(v)
        return {"a": [a.dtype.str, list(a.shape), base64.b64encode(a.tobytes()).decode()]}
    if isinstance(v, np.generic):
        if v.dtype.kind not in _KINDS:
            raise StateError(f"cannot serialise a value of dtype {v.dtype}")
        return {"s": [v.dtype.str, base64.b64encode(v.tobytes()).decode()]}
    if isinstance(v, dict):
        return {"d": [[_enc(k, depth + 1), _enc(x, depth + 1)] for k, x in v.items()]}
    if isinstance(v, list | tuple):
        return {"l" if isinstance(v, list) else "t": [_enc(x, depth + 1) for x in v]}
    raise StateError(f"cannot serialise a value of type {type(v).__name__}")


def _dtype(text: Any) -> np.dtype:
    try:
        dt = np.dtype(text) if isinstance(text, str) else None
    except TypeError:
        dt = None
    if dt is None or dt.kind not in _KINDS:
        raise StateError(f"dtype {text!r} is not allowed")
    return dt


def _bytes(text: Any) -> bytes:
    if not isinstance(text, str):
        raise StateError("array data must be base64 text")
    try:
        return base64.b64decode(text, validate=True)
    except ValueError as exc:
        raise StateError(f"array data: {exc}") from None


def _dec(v: Any, depth: int = 0) -> Any:
    if depth > _DEPTH:
        raise StateError("the state is nested too deeply")
    if v is None or isinstance(v, bool | int | float | str):
        return v
    if not isinstance(v, dict) or len(v) != 1:
        raise StateError("expected a tagged value")
    (tag, body), = v.items()
    if not isinstance(body, list):
        raise StateError(f"tag {tag!r}: expected a list")
    if tag == "d":
        out = {}
        for pair in body:
            if not isinstance(pair, list) or len(pair) != 2:
                raise StateError("a dict entry must be [key, value]")
            key = _dec(pair[0], depth + 1)
            if not isinstance(key, str | int | float | bool | type(None)):
                raise StateError("a dict key must be a scalar")
            out[key] = _dec(pair[1], depth + 1)
        return out
    if tag in ("l", "t"):
        items = [_dec(x, depth + 1) for x in body]
        return items if tag == "l" else tuple(items)
    if tag == "a" and len(body) == 3:
        dt, shape, data = _dtype(body[0]), body[1], _bytes(body[2])
        if not isinstance(shape, list) or not all(type(n) is int and n >= 0 for n in shape):
            raise StateError("an array shape must be a list of sizes")
        if int(np.prod(shape, dtype=np.int64)) * dt.itemsize != len(data):
            raise StateError("array data does not match its shape")
        return np.frombuffer(data, dtype=dt).reshape(shape).copy()
    if tag == "s" and len(body) == 2:
        dt, data = _dtype(body[0]), _bytes(body[1])
        if len(data) != dt.itemsize:
            raise StateError("scalar data does not match its dtype")
        return np.frombuffer(data, dtype=dt)[0]
    raise StateError(f"unknown tag {tag!r}")


def dumps(state: dict[str, Any]) -> bytes:
    """``state`` (a dict of the values above) as bytes; StateError for anything else."""
    return MAGIC + json.dumps(_enc(state), separators=(",", ":")).encode()


def loads(data: bytes) -> dict[str, Any]:
    """The state :func:`dumps` wrote; StateError for any other bytes (nothing is run)."""
    data = bytes(data)
    if not data.startswith(MAGIC):
        raise StateError("not a serialised state of this layout (no header)")
    try:
        doc = json.loads(data[len(MAGIC):])
    except (ValueError, RecursionError) as exc:
        raise StateError(f"not JSON: {exc}") from None
    state = _dec(doc)
    if not isinstance(state, dict):
        raise StateError("the state must be a dict")
    return state
