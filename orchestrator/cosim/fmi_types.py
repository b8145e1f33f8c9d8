"""The FMI variable types the master carries, across FMI 2 and FMI 3, in one table.

A :class:`~orchestrator.cosim.units.Variable`'s ``type`` is the master's name of its type:
FMI 2's names for the types both versions share (FMI 2 ``Real`` is FMI 3 ``Float64``,
``Integer`` is ``Int32``; ``Boolean``, ``String`` and ``Enumeration`` keep their names),
FMI 3's own for the rest (``Float32``, ``Int8``..``UInt64``, ``Binary``). So a connection
between an FMI 2 ``Real`` and an FMI 3 ``Float64`` is between two ports of one type, and
the scenario checks compare ``type`` alone. ``Variable.fmi_type`` keeps the name the
modelDescription uses, for ``info``.

Numeric values travel in the float64 signal row: every type here is exact in a float64
except Int64 and UInt64 beyond 2**53, which the FMI 3 unit refuses when it reads one.
"""

from __future__ import annotations

import numpy as np

# FMI 3 type -> the master's name (see above)
FROM_FMI3 = {"Float64": "Real", "Int32": "Integer", "Float32": "Float32", "Int8": "Int8",
             "UInt8": "UInt8", "Int16": "Int16", "UInt16": "UInt16", "UInt32": "UInt32",
             "Int64": "Int64", "UInt64": "UInt64", "Boolean": "Boolean", "String": "String",
             "Binary": "Binary", "Enumeration": "Enumeration"}
# the master's name -> the suffix of an FMI 3 get/set call (fmi3Get<suffix>); an FMI 3
# Enumeration travels as Int64
FMI3_CALL = {"Real": "Float64", "Integer": "Int32", "Enumeration": "Int64",
             **{t: t for t in ("Float32", "Int8", "UInt8", "Int16", "UInt16", "UInt32",
                               "Int64", "UInt64", "Boolean", "String", "Binary")}}
# the master's name -> the suffix of an FMI 2 call (Enumeration travels as Integer)
FMI2_CALL = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer",
             "Boolean": "Boolean", "String": "String"}
# the C value type of each FMI 3 call suffix (fmi3Boolean is C bool: one byte)
DTYPES = {"Float64": np.float64, "Float32": np.float32, "Int8": np.int8, "UInt8": np.uint8,
          "Int16": np.int16, "UInt16": np.uint16, "Int32": np.int32, "UInt32": np.uint32,
          "Int64": np.int64, "UInt64": np.uint64, "Boolean": np.bool_}
# carried outside the signal row (a table of Python values, passed along connections)
NOT_IN_ROW = frozenset({"String", "Binary"})
FLOATS = frozenset({"Real", "Float32"})
INTEGERS = frozenset({"Integer", "Int8", "UInt8", "Int16", "UInt16", "UInt32", "Int64",
                      "UInt64"})
# the values of each integer type (FMI 2 Integer is Int32)
INT_RANGE = {"Integer": (-2**31, 2**31 - 1), "Int8": (-2**7, 2**7 - 1), "UInt8": (0, 2**8 - 1),
             "Int16": (-2**15, 2**15 - 1), "UInt16": (0, 2**16 - 1), "UInt32": (0, 2**32 - 1),
             "Int64": (-2**63, 2**63 - 1), "UInt64": (0, 2**64 - 1)}
EXACT_LIMIT = 2 ** 53  # the largest magnitude a float64 holds every integer up to


def call_name(version: str, get: bool, type_: str) -> str:
    """The FMI function that gets or sets ``type_`` in an FMU of FMI ``version``
    (``fmi2GetReal``, ``fmi3SetFloat32``, ...)."""
    if version.startswith("3"):
        return ("fmi3Get" if get else "fmi3Set") + FMI3_CALL[type_]
    return ("fmi2Get" if get else "fmi2Set") + FMI2_CALL[type_]


def python_value(type_: str, text):
    """A modelDescription start value (one element) in its Python type."""
    if type_ in FLOATS:
        return float(text)
    if type_ in INTEGERS or type_ == "Enumeration":
        return int(text)
    if type_ == "Boolean":
        return text in (True, 1, "true", "1")
    if type_ == "Binary":
        return bytes.fromhex(text) if isinstance(text, str) else bytes(text)
    return text
