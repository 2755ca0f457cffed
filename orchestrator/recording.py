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
    def __init__(self, columns):
        self.columns = tuple(columns)
        self.rows = []
        self.error = None

    def row(self, values):
        self.rows.append(tuple(values))

    def stop(self, error):
        self.error = error

    def result(self):
        dtype = [(name, np.float64) for name in self.columns]
        return np.array(self.rows, dtype=dtype) if self.rows else np.zeros(0, dtype)


def versions():
    import fmpy
    import pythonfmu

    from astftsmc import __version__
    return {"astftsmc-fmi": __version__, "python": platform.python_version(),
            "numpy": np.__version__, "fmpy": fmpy.__version__,
            "pythonfmu": pythonfmu.__version__}


def write(path, result, metadata):
    """``path`` (CSV) and ``path`` with suffix .json; returns both paths."""
    from fmpy.util import write_csv

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_csv(str(path), result)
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
