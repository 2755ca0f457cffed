"""Recording: what is kept of a run.

A :class:`Recorder` is a master observer: it receives the column names, then one row
at the start time and one per communication point (values read after the exchange of
that point), and keeps them in memory, so that a run stopped by an error still has
every row before it. :func:`write` saves a result as CSV (``fmpy.util.read_csv``
reads it back) with a JSON file of metadata beside it.
"""

import json
import platform
from pathlib import Path

import numpy as np


class Recorder:
    """Rows of float64 in one array allocated for the whole run.

    The master binds it to its bus (:meth:`bind`: where each column's value lives)
    and calls :meth:`sample` once per communication point; :meth:`row` adds a row of
    given values. :meth:`result` is a structured view of the rows so far, no copy."""

    def __init__(self, columns, capacity=0):
        self.columns = tuple(columns)
        self.buffer = np.empty((max(capacity, 1), len(self.columns)))
        self.count = 0
        self._sources = []
        self.error = None

    def _grow(self):
        bigger = np.empty((2 * len(self.buffer), len(self.columns)))
        bigger[:self.count] = self.buffer[:self.count]
        self.buffer = bigger

    def row(self, values):
        if self.count == len(self.buffer):
            self._grow()
        self.buffer[self.count] = values
        self.count += 1

    def bind(self, slots, arrays):
        """Column j + 1 is ``arrays[kind][i]`` for slots[j] = (kind, i)."""
        by_kind = {}
        for column, (kind, i) in enumerate(slots, start=1):
            by_kind.setdefault(kind, ([], []))
            by_kind[kind][0].append(column)
            by_kind[kind][1].append(i)
        self._sources = []
        for kind, (columns, index) in by_kind.items():
            whole = columns == list(range(1, len(self.columns)))
            array = arrays[kind]
            if index == list(range(len(array))):
                index = slice(None)         # the bus as it is: a plain copy
            else:
                index = np.array(index, dtype=np.intp)
            self._sources.append((array, index, slice(1, None) if whole
                                  else np.array(columns)))

    def sample(self, time):
        """One row: the time and the bound values as they are now."""
        if self.count == len(self.buffer):
            self._grow()
        row = self.buffer[self.count]
        row[0] = time
        for array, index, columns in self._sources:
            row[columns] = array[index]
        self.count += 1

    def stop(self, error):
        self.error = error

    def result(self):
        """The rows so far as a structured array with one float64 field per column."""
        dtype = np.dtype([(name, np.float64) for name in self.columns])
        return np.ascontiguousarray(self.buffer[:self.count]).view(dtype).reshape(-1)


def versions():
    import fmpy
    import pythonfmu

    from astftsmc import __version__
    return {"astftsmc-fmi": __version__, "python": platform.python_version(),
            "numpy": np.__version__, "fmpy": fmpy.__version__,
            "pythonfmu": pythonfmu.__version__}


def write_csv(path, result):
    """A structured array as CSV in the layout of ``fmpy.util.write_csv`` (quoted
    header, one row per line), each number written as the shortest text that reads
    back as the same double (repr), without FMPy's per-element indexing."""
    names = result.dtype.names
    with open(path, "w") as f:
        f.write(",".join(f'"{n}"' for n in names) + "\n")
        columns = [result[n].tolist() for n in names]
        f.writelines(",".join(map(repr, row)) + "\n" for row in zip(*columns))


def write(path, result, metadata):
    """``path`` (CSV) and ``path`` with suffix .json; returns both paths."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_csv(path, result)
    meta_path = path.with_suffix(".json")
    meta_path.write_text(json.dumps({**metadata, "versions": versions()}, indent=2,
                                    default=str))
    return path, meta_path


def unqualified(result):
    """The result with columns renamed from "component.variable" to "variable" (the
    port names plots and metrics use); refuses names that would collide."""
    names = [n.partition(".")[2] or n for n in result.dtype.names]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise ValueError(f"variables {dup} exist in several components")
    out = result.copy()
    out.dtype.names = names
    return out
