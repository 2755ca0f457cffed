"""The FMI 2.0 and 3.0 scalar types the master hosts, in one place: what each one is
on the master's side (its canonical name, shared by FMI 2.0 and 3.0 where the two
are the same C type), its range, the numpy type of its bus and recorded column, and
which connections between two types are allowed.

A connection joins two variables of the same canonical type, or widens without loss
(:data:`WIDENS`): a signed integer into a wider signed one (Int8 -> Int16 -> Int32
-> Int64), an unsigned one into a wider unsigned or signed one (UInt8 -> UInt16 ->
UInt32 -> UInt64, UInt8 -> Int16, UInt16 -> Int32, UInt32 -> Int64), Float32 ->
Float64, and an Enumeration into an Int32 or Int64 (its value is an integer; the
reverse is refused: an integer need not be one of the items). FMI 2.0's Real is
FMI 3.0's Float64 and its Integer FMI 3.0's Int32: they connect both ways."""

import numpy as np

#: FMI 2.0 and 3.0 types as one: an FMI 3.0 Float64 port connects to a Real one,
#: an Int32 to an Integer; every other type is its own
CANONICAL_TYPE = {"Real": "Real", "Float64": "Real", "Integer": "Integer",
                  "Int32": "Integer", "Enumeration": "Enumeration",
                  "Boolean": "Boolean", "String": "String", "Float32": "Float32",
                  "Int8": "Int8", "UInt8": "UInt8", "Int16": "Int16",
                  "UInt16": "UInt16", "UInt32": "UInt32", "Int64": "Int64",
                  "UInt64": "UInt64", "Binary": "Binary"}
#: every FMI 3.0 scalar type the master hosts (Clock is not one: no event mode)
FMI3_TYPES = ("Float32", "Float64", "Int8", "UInt8", "Int16", "UInt16", "Int32",
              "UInt32", "Int64", "UInt64", "Boolean", "String", "Binary", "Enumeration")
#: the range of each canonical integer type (an FMI 2.0 Enumeration is an fmi2Integer,
#: an FMI 3.0 one an fmi3Int64: the loaders check against the version's)
INTEGER_RANGE = {"Int8": (-2 ** 7, 2 ** 7 - 1), "UInt8": (0, 2 ** 8 - 1),
                 "Int16": (-2 ** 15, 2 ** 15 - 1), "UInt16": (0, 2 ** 16 - 1),
                 "Integer": (-2 ** 31, 2 ** 31 - 1), "UInt32": (0, 2 ** 32 - 1),
                 "Int64": (-2 ** 63, 2 ** 63 - 1), "UInt64": (0, 2 ** 64 - 1)}
#: the floating-point types: Real (Float64) and Float32
FLOATS = ("Real", "Float32")
#: the largest finite Float32
FLOAT32_MAX = float(np.finfo(np.float32).max)

#: canonical type -> the canonical types it may feed besides itself (lossless)
WIDENS = {"Int8": ("Int16", "Integer", "Int64"), "Int16": ("Integer", "Int64"),
          "Integer": ("Int64",),
          "UInt8": ("UInt16", "UInt32", "UInt64", "Int16", "Integer", "Int64"),
          "UInt16": ("UInt32", "UInt64", "Integer", "Int64"),
          "UInt32": ("UInt64", "Int64"), "Float32": ("Real",),
          "Enumeration": ("Integer", "Int64")}


def canonical(fmi_type):
    return CANONICAL_TYPE.get(fmi_type, fmi_type)


def feeds(source_type, target_type):
    """Whether an output of FMI type ``source_type`` may feed an input of
    ``target_type`` (same canonical type, or a widening of :data:`WIDENS`)."""
    a, b = canonical(source_type), canonical(target_type)
    return a == b or b in WIDENS.get(a, ())


def integer_range(v, fmi_version):
    """(low, high) of an integer or Enumeration variable, None for other types."""
    kind = canonical(v.type)
    if kind == "Enumeration":
        return INTEGER_RANGE["Int64" if fmi_version == 3 else "Integer"]
    return INTEGER_RANGE.get(kind)

#: the recorded column type of Binary values: bytes objects, the dtype marked so
#: that a result's writers tell them from Strings (CSV: quoted hex; Parquet: binary)
BINARY = np.dtype(object, metadata={"fmi": "Binary"})
#: a recorded column's FMI type, by its numpy type (object: String, or BINARY)
COLUMN_FMI_TYPE = {"f8": "Real", "f4": "Float32", "i1": "Int8", "u1": "UInt8",
                   "i2": "Int16", "u2": "UInt16", "i4": "Integer", "u4": "UInt32",
                   "i8": "Int64", "u8": "UInt64", "b1": "Boolean"}


def is_binary(dtype):
    return (np.dtype(dtype).metadata or {}).get("fmi") == "Binary"


def column_fmi_type(dtype):
    """The FMI type a recorded column of numpy type ``dtype`` holds ("Real",
    "Integer", "Boolean", "String", FMI 3.0's own names for the others)."""
    dtype = np.dtype(dtype)
    if dtype.kind == "O":
        return "Binary" if is_binary(dtype) else "String"
    return COLUMN_FMI_TYPE.get(f"{dtype.kind}{dtype.itemsize}", "Real")


def column_dtype(fmi_type):
    """The numpy type of a recorded column of ``fmi_type`` (as
    :func:`column_fmi_type` names them; Enumeration: int32), None if unknown."""
    if fmi_type == "String":
        return np.dtype(object)
    if fmi_type == "Binary":
        return BINARY
    if fmi_type == "Enumeration":
        return np.dtype(np.int32)
    for code, name in COLUMN_FMI_TYPE.items():
        if name == fmi_type:
            return np.dtype(code)
    return None
