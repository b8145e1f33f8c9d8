"""A small TOML writer for scenario documents: nested tables of strings, numbers, booleans
and lists (no arrays of tables). ``tomllib`` reads its output back to the same document."""

from __future__ import annotations

import json
import math
import re
from typing import Any


def dumps(doc: dict[str, Any], comments: list[str] = ()) -> str:
    lines = [f"# {c}" for c in comments]
    _table(doc, [], lines)
    return "\n".join(lines) + "\n"


def _table(table: dict[str, Any], path: list[str], lines: list[str]) -> None:
    scalars = {k: v for k, v in table.items() if not isinstance(v, dict)}
    tables = {k: v for k, v in table.items() if isinstance(v, dict)}
    if path and (scalars or not tables):
        lines += ["", "[" + ".".join(_key(k) for k in path) + "]"] if lines else \
            ["[" + ".".join(_key(k) for k in path) + "]"]
    lines += [f"{_key(k)} = {toml_value(v)}" for k, v in scalars.items()]
    for k, v in tables.items():
        _table(v, [*path, k], lines)


def _key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k, ensure_ascii=False)


def toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else "nan" if math.isnan(v) else \
            ("inf" if v > 0 else "-inf")
    if isinstance(v, str):  # JSON's escapes are TOML basic-string escapes
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        if any(isinstance(x, dict) for x in v):
            raise TypeError("arrays of tables are not written")
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} {v!r} as TOML")
