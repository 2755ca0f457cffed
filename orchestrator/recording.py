"""Recording: what is kept of a run.

A :class:`Recorder` is a master observer: it receives the column names, then one row
at the start time and one per recorded communication point (values read after the
exchange of that point) into a bounded buffer (:data:`CHUNK_BYTES`), and hands each
full buffer, a chunk, to its sinks as the run goes, so that memory does not grow
with the run's length and a run stopped by an error still has every row before it.
It keeps the first rows (all of them by default) for ``RunResult.rows``.
:class:`ResultFile` is the sink that writes a result file: CSV (``fmpy.util.read_csv``
reads it back) or Parquet, with a JSON file of metadata beside it; :func:`write`
writes a whole result at once the same way.

Writing never loses or mixes results: :func:`check_output` refuses, before a run,
an output that is a folder, not a regular file, not writable, the CSV's own
metadata file, or a file given in ``protect`` (the scenario, an FMU), or a result
that is certain to exceed the process's file-size limit; :func:`check_provenance`
refuses to replace a result another scenario wrote. The rows go into a temporary
file in the same folder, and when the run has ended (however it ended) it is
renamed into place (a reader sees the old file or the new one, never a part),
holding an exclusive lock on the folder (``fcntl.flock``) so that concurrent runs
replace the pair result + JSON one after the other, with SIGINT and SIGTERM held
back until both are in place. A process killed outright (SIGKILL) leaves its
temporary file (``.<name>.<pid>-<start>.<random>.tmp``) beside the output, the old
result intact; the next run removes it (orchestrator.leftovers).
"""

import contextlib
import json
import os
import platform
import re
import signal
import stat
import tempfile
import threading
from pathlib import Path

import numpy as np

from .fmitypes import BINARY, column_dtype, column_fmi_type, is_binary
from .leftovers import tag


#: The recorder's buffer: at most this many bytes of rows (8 per value) before they
#: go to the sinks, so that a run's memory does not grow with its length.
CHUNK_BYTES = 4 * 1024 * 1024
#: ... and at most this many rows (and at least the smaller number)
CHUNK_ROWS = (16, 65536)


def chunk_rows(n_columns):
    """The rows of one chunk of a recording of ``n_columns`` columns."""
    return max(CHUNK_ROWS[0], min(CHUNK_ROWS[1], CHUNK_BYTES // (8 * max(n_columns, 1))))


def _held_apart(t):
    """Whether a column of numpy type ``t`` is kept in a list beside the float64
    buffer: Strings and Binaries (objects), and 64-bit integers, which a double
    does not hold exactly."""
    t = np.dtype(t)
    return t.kind == "O" or (t.kind in "iu" and t.itemsize == 8)


class Recorder:
    """Rows in a bounded float64 buffer (every number of 32 bits or fewer is exact
    in a double), String, Binary and 64-bit integer values in lists, passed on a
    chunk at a time.

    The master binds it to its bus (:meth:`bind`: where each column's value lives)
    and calls :meth:`sample` once per recorded point; :meth:`row` adds a row of given
    values. Once the buffer holds :func:`chunk_rows` rows, :meth:`flush` hands them,
    as a structured array (``types``: one numpy type per column, int32 for Integer
    and Enumeration, bool for Boolean, object for String, as FMPy's results have
    them), to each sink (``sink.write(chunk)``; ``sink.begin(dtype)`` first) and
    keeps a copy of the first ``keep_bytes`` of rows (None: every row) for
    :meth:`result`. :meth:`flush` at the end passes on the rest; ``count`` is the rows
    recorded in all."""

    def __init__(self, columns, types=None, sinks=(), keep_bytes=None):
        self.columns = tuple(columns)
        self.types = tuple(types) if types is not None else \
            (np.float64,) * len(self.columns)
        if len(self.types) != len(self.columns):
            raise ValueError("one type per column")
        self.dtype = np.dtype(list(zip(self.columns, self.types)))
        self.buffer = np.empty((chunk_rows(len(self.columns)), len(self.columns)))
        self.held = 0                   # rows in the buffer
        self.flushed = 0                # rows handed on before them
        self.keep = None if keep_bytes is None else \
            keep_bytes // (8 * max(len(self.columns), 1))
        # the rows kept: copies of the chunks (every row), or the first rows in one
        # array of their bound (pages untouched until rows arrive: no memory before)
        self.kept = [] if self.keep is None else [np.empty(self.keep, self.dtype)]
        self._sources = []
        self._strings = []              # (column, the bus's list, its slot)
        self.strings = {j: [] for j, t in enumerate(self.types) if _held_apart(t)}
        self.sinks = tuple(sinks)
        for sink in self.sinks:
            sink.begin(self.dtype)
        self.error = None

    @property
    def count(self):
        return self.flushed + self.held

    @property
    def room(self):
        """Rows the buffer takes before the next flush (at least 1)."""
        return len(self.buffer) - self.held

    def row(self, values):
        numbers = [float("nan") if j in self.strings else v
                   for j, v in enumerate(values)]
        self.buffer[self.held] = numbers
        for j in self.strings:
            self.strings[j].append(values[j])
        self.added(1)

    def bind(self, slots, arrays):
        """Column j + 1 is ``arrays[kind][i]`` for slots[j] = (kind, i) (a String
        bus is a list of str, a Binary one of bytes)."""
        by_kind = {}
        self._strings = []
        for column, (kind, i) in enumerate(slots, start=1):
            if column in self.strings:
                self._strings.append((column, arrays[kind], i))
                continue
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
        row = self.buffer[self.held]
        row[0] = time
        for array, index, columns in self._sources:
            row[columns] = array[index]
        for column, strings, i in self._strings:
            self.strings[column].append(strings[i])
        self.added(1)

    def added(self, rows):
        """``rows`` more rows are in the buffer (the compiled loop writes them there
        itself); a full buffer is flushed."""
        self.held += rows
        if self.held == len(self.buffer):
            self.flush()

    def stop(self, error):
        self.error = error

    def _chunk(self):
        """The buffer's rows as a structured array (a view, no copy, when every
        column is a float64)."""
        n = self.held
        if all(t is np.float64 for t in self.types):
            return self.buffer[:n].view(self.dtype).reshape(-1)
        out = np.empty(n, self.dtype)
        for j, (name, t) in enumerate(zip(self.columns, self.types)):
            if j in self.strings and np.dtype(t).kind == "O":
                column = np.empty(n, object)
                column[:] = self.strings[j][:n]
                out[name] = column
            elif j in self.strings:         # 64-bit integers, exact
                out[name] = np.array(self.strings[j][:n], dtype=t)
            elif t is np.bool_:
                out[name] = self.buffer[:n, j] != 0.0
            else:
                out[name] = self.buffer[:n, j]
        return out

    def _wanted(self):
        """How many of the buffer's rows are kept."""
        if self.keep is None:
            return self.held
        return max(0, min(self.held, self.keep - self.flushed))

    def flush(self):
        """The buffer's rows to the sinks (and the kept rows); the buffer empty."""
        if not self.held:
            return
        chunk = self._chunk()
        for sink in self.sinks:
            sink.write(chunk)
        self._keep(chunk)
        self.flushed += self.held
        self.held = 0
        for strings in self.strings.values():
            strings.clear()

    def _keep(self, chunk):
        wanted = self._wanted()
        if not wanted:
            return
        if self.keep is None:
            self.kept.append(chunk[:wanted].copy())
        else:
            self.kept[0][self.flushed:self.flushed + wanted] = chunk[:wanted]

    def result(self):
        """The rows kept as a structured array, one field per column of its type
        (call :meth:`flush` first: the rows still in the buffer are not in it)."""
        if self.keep is not None:
            return self.kept[0][:min(self.flushed, self.keep)]
        if len(self.kept) > 1:      # one array from now on: not held twice
            self.kept = [np.concatenate(self.kept)]
        return self.kept[0] if self.kept else np.empty(0, self.dtype)


def versions():
    from importlib.metadata import PackageNotFoundError, version

    import fmpy
    import pythonfmu
    try:        # the distribution's version, not the mathematics package's
        __version__ = version("astftsmc-fmi")
    except PackageNotFoundError:
        __version__ = "not installed"
    return {"astftsmc-fmi": __version__, "python": platform.python_version(),
            "numpy": np.__version__, "fmpy": fmpy.__version__,
            "pythonfmu": pythonfmu.__version__}


def _quoted(text):
    """A String value as a CSV field: in double quotes, a quote doubled (RFC 4180)."""
    return '"' + str(text).replace('"', '""') + '"'


def _literals(column):
    """The CSV text of each value of a result column, by its type: a float as the
    shortest text that reads back as the same double (repr), an integer as an
    integer, a Boolean as 1 or 0, a String quoted. An iterator over str."""
    kind = column.dtype.kind
    if is_binary(column.dtype):                  # Binary: quoted hex digits
        return (_quoted(bytes(v).hex()) for v in column.tolist())
    if kind == "f":
        return map(repr, column.tolist())
    if kind in "iu":
        return map(str, column.tolist())
    if kind == "b":
        return ("1" if v else "0" for v in column.tolist())
    return map(_quoted, column.tolist())


#: Below this many values a table is written by _literals alone: importing pyarrow
#: (0.1 s) would cost more than its formatter saves (about 0.7 us a float).
_ARROW_FROM = 50_000
#: Rows formatted at once by the Arrow path: its text is never held whole, and
#: Arrow's memory pool keeps what a block took (46 columns: 17 MB at 1024 rows, 46
#: MB at 4096, as fast).
_ARROW_ROWS = 1024


def _float_texts(column):
    """``repr`` of each float of ``column`` as an Arrow string array, from Arrow's
    shortest round-trip formatter (double-conversion, C++), five times faster than
    repr. Both write the same shortest digits; they lay them out differently where
    the decimal exponent is -9 to -5 (Arrow: ``1e-7``, ``0.00001``; repr:
    ``1e-07``, ``1e-05``) or 10 to 15 (Arrow: ``1e+10``; repr: ``10000000000.0``),
    and Arrow writes a whole number without ``.0``. Those values, taken with a
    margin around each boundary, get their text from repr itself.
    tests/test_recording.py holds the two equal."""
    import pyarrow as pa
    import pyarrow.compute as pc
    column = np.asarray(column, dtype=np.float64)   # repr is of the double
    text = pc.cast(pa.array(column), pa.string())
    size = np.abs(column)
    with np.errstate(invalid="ignore"):
        whole = (column == np.trunc(column)) & (size < 9e9)
        laid_out_apart = ((size >= 9e-10) & (size < 1.1e-4)) | \
            ((size >= 9e9) & (size < 1.1e16))
    if whole.any():
        dotted = pc.binary_join_element_wise(text.filter(pa.array(whole)), ".0", "")
        text = pc.replace_with_mask(text, pa.array(whole), dotted)
    if laid_out_apart.any():
        texts = pa.array(list(map(repr, column[laid_out_apart].tolist())), pa.string())
        text = pc.replace_with_mask(text, pa.array(laid_out_apart), texts)
    return text


def _lines(result):
    """The CSV body of ``result``, a block of rows at a time."""
    names = result.dtype.names
    if len(result) * len(names) < _ARROW_FROM:
        columns = [_literals(result[n]) for n in names]
        yield "".join(",".join(row) + "\n" for row in zip(*columns))
        return
    import pyarrow as pa
    import pyarrow.compute as pc
    for start in range(0, len(result), _ARROW_ROWS):
        block = result[start:start + _ARROW_ROWS]
        columns = [_float_texts(block[n]) if block.dtype[n].kind == "f"
                   else pa.array(list(_literals(block[n])), pa.string())
                   for n in names]
        rows = pc.binary_join_element_wise(*columns, ",").to_pylist()
        yield "\n".join(rows) + "\n"


def _header(names):
    return ",".join(f'"{n}"' for n in names) + "\n"


class _CsvFormat:
    """Rows appended to a CSV file as :func:`write_csv` lays them out: the text of a
    chunk does not depend on where the chunks begin (tests/test_recording.py)."""

    def __init__(self, path, dtype):
        self.file = open(path, "w")
        self.file.write(_header(dtype.names))

    def write(self, chunk):
        self.file.writelines(_lines(chunk))

    def close(self):
        self.file.close()


#: a result column's Arrow type, by its numpy type (object: a String, or Binary)
_ARROW_TYPES = {"f8": "float64", "f4": "float32", "i1": "int8", "u1": "uint8",
                "i2": "int16", "u2": "uint16", "i4": "int32", "u4": "uint32",
                "i8": "int64", "u8": "uint64", "b1": "bool_"}


def _arrow_type(pa, dtype):
    if dtype.kind == "O":
        return pa.binary() if is_binary(dtype) else pa.string()
    return getattr(pa, _ARROW_TYPES[f"{dtype.kind}{dtype.itemsize}"])()


class _ParquetFormat:
    """Rows appended to a Parquet file, one row group per chunk, each column of its
    type (float64, int32, bool, string, FMI 3.0's others as Arrow's own)."""

    def __init__(self, path, dtype):
        import pyarrow as pa
        import pyarrow.parquet as pq
        self.pa = pa
        self.schema = pa.schema([(n, _arrow_type(pa, dtype[n])) for n in dtype.names])
        self.writer = pq.ParquetWriter(path, self.schema)

    def write(self, chunk):
        pa = self.pa
        columns = [pa.array(chunk[f.name].tolist() if f.type in (pa.string(), pa.binary())
                            else chunk[f.name], f.type) for f in self.schema]
        self.writer.write_table(pa.Table.from_arrays(columns, schema=self.schema))

    def close(self):
        self.writer.close()


def write_csv(path, result):
    """A structured array as CSV in the layout of ``fmpy.util.write_csv`` (quoted
    header, one row per line), each value as :func:`_literals` writes it, without
    FMPy's per-element indexing. ``fmpy.util.read_csv`` reads it back when it has
    no String column (FMPy 0.3.32 reads every field as a number); :func:`read_csv`
    reads any of ours with each column's type."""
    f = _CsvFormat(path, result.dtype)
    try:
        f.write(result)
    finally:
        f.close()


def read_parquet(path):
    """A result Parquet file of ours back as a structured array with each column's
    type (as :func:`read_csv` gives a CSV's)."""
    import pyarrow.parquet as pq
    table = pq.read_table(path)
    kinds = {"double": np.float64, "float": np.float32, "bool": np.bool_,
             "string": object, "large_string": object, "binary": BINARY,
             **{name: np.dtype(name) for name in ("int8", "uint8", "int16", "uint16",
                                                  "int32", "uint32", "int64", "uint64")}}
    types = [kinds.get(str(f.type), np.float64) for f in table.schema]
    out = np.empty(table.num_rows, np.dtype(list(zip(table.column_names, types))))
    for name, t in zip(table.column_names, types):
        values = table[name].to_numpy(zero_copy_only=False)
        if np.dtype(t).kind == "O":
            column = np.empty(len(values), object)
            column[:] = list(values)
            values = column
        out[name] = values
    return out


_WHOLE = re.compile(r"[+-]?[0-9]+")


def read_csv(path):
    """A result CSV of ours back as a structured array with each column's type: a
    quoted column as str (object), a column of whole numbers as int32 (Integer,
    Enumeration; a Boolean's 0 and 1 too, unless the JSON beside the CSV lists the
    column as Boolean in its ``"columns"``), anything else as float64; a column the
    JSON lists with an FMI 3.0 type as that type (Binary: bytes from its hex)."""
    import csv
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise ValueError(f"{path}: empty CSV")
    names, body = rows[0], rows[1:]
    quoted = set()
    if body:        # QUOTE_NONNUMERIC reads an unquoted field as a float: which are not
        with open(path, newline="") as f:
            reader = csv.reader(f, quoting=csv.QUOTE_NONNUMERIC)
            next(reader)
            first = next(reader)
        quoted = {j for j, v in enumerate(first) if isinstance(v, str)}
    declared = {}
    meta = Path(path).with_suffix(".json")
    if meta.is_file():
        try:
            declared = json.loads(meta.read_text(encoding="utf-8")).get("columns") or {}
        except (OSError, ValueError, AttributeError):
            declared = {}
    types = []
    for j, name in enumerate(names):
        kind = declared.get(name) if isinstance(declared, dict) else None
        if kind not in (None, "Real", "Integer", "Enumeration", "Boolean", "String") \
                and column_dtype(kind) is not None:
            types.append(column_dtype(kind))
        elif kind == "String" or j in quoted:
            types.append(object)
        elif kind == "Boolean":
            types.append(np.bool_)
        elif kind in ("Integer", "Enumeration") or (
                kind is None and body and all(_WHOLE.fullmatch(r[j]) for r in body)):
            types.append(np.int32)
        else:
            types.append(np.float64)
    out = np.empty(len(body), np.dtype(list(zip(names, types))))
    for j, (name, t) in enumerate(zip(names, types)):
        values = [r[j] for r in body]
        if is_binary(t):
            column = np.empty(len(body), object)
            column[:] = [bytes.fromhex(v) for v in values]
            out[name] = column
        elif t is object:
            column = np.empty(len(body), object)
            column[:] = values
            out[name] = column
        elif np.dtype(t).kind in "iu" and np.dtype(t) != np.int32:
            out[name] = [int(v) for v in values]            # 64-bit: exact
        elif np.dtype(t).kind == "f" and np.dtype(t) != np.float64:
            out[name] = np.array(values, dtype=np.float64)  # the double of a Float32
        elif t is np.bool_:
            out[name] = [v.strip() not in ("0", "0.0", "false", "False") for v in values]
        else:
            out[name] = np.array(values, dtype=np.float64 if t is np.float64 else np.int64)
    return out


class OutputError(ValueError):
    """An output path that cannot take the result: one line naming it."""


class WriteConflict(OutputError):
    """The output was written meanwhile by another scenario: this run's result went
    to :attr:`written` (csv, json) instead."""

    def __init__(self, message, written):
        super().__init__(message)
        self.written = written


def output_paths(path):
    """(CSV, JSON) paths of a result written at ``path``."""
    path = Path(path)
    return path, path.with_suffix(".json")


def _same(a, b):
    try:
        return Path(a).resolve() == Path(b).resolve() or \
            (Path(a).exists() and Path(b).exists() and os.path.samefile(a, b))
    except OSError:
        return False


def check_output(path, protect=(), minimum_bytes=0):
    """Refuse (OutputError) an output path that cannot take a result, before a run.

    ``protect`` is [(path, what)] of files the result must not replace (the
    scenario, the FMUs); ``minimum_bytes`` the least the CSV will take (refused if
    over the file-size limit, RLIMIT_FSIZE)."""
    csv, meta = output_paths(path)
    if csv.suffix.lower() == ".json" or _same(csv, meta):
        raise OutputError(f"{csv}: the CSV would be its own metadata file {meta.name}; "
                          "give a .csv name")
    if csv.name in ("", ".", ".."):
        raise OutputError(f"{csv}: not a file name")
    for p in (csv, meta):
        for other, what in protect:
            if _same(p, other):
                raise OutputError(f"{p}: is {what}; refusing to overwrite it")
        if p.is_symlink() or p.exists():
            if p.is_dir():
                raise OutputError(f"{p}: is a folder, not a file")
            try:
                mode = os.stat(p).st_mode
            except OSError as e:
                raise OutputError(f"{p}: cannot use it: {e.strerror}") from None
            if not stat.S_ISREG(mode):
                raise OutputError(f"{p}: is not a regular file")
    parent = csv.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise OutputError(f"{csv}: {parent} is not a folder") from None
    except OSError as e:
        raise OutputError(f"{csv}: cannot make the folder {parent}: {e.strerror}") from None
    try:
        fd, probe = tempfile.mkstemp(dir=parent, prefix=f".{csv.name}.{tag()}.",
                                    suffix=".probe")
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise OutputError(f"{csv}: cannot write in {parent}: {e.strerror}") from None
    try:
        import resource
        limit = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
        unlimited = limit == resource.RLIM_INFINITY
    except (ImportError, OSError, ValueError):
        unlimited = True
    if not unlimited and minimum_bytes > limit:
        raise OutputError(f"{csv}: the result takes at least {minimum_bytes} bytes, more "
                          f"than this process's file-size limit of {limit} bytes "
                          "(ulimit -f)")


def provenance(path):
    """The scenario the result at ``path`` says it came from; None if there is no
    result there; "" if there is one without readable metadata."""
    csv, meta = output_paths(path)
    if not (csv.exists() or meta.exists()):
        return None
    try:
        scenario = json.loads(meta.read_text(encoding="utf-8")).get("scenario")
    except (OSError, ValueError, AttributeError):
        return ""
    return scenario if isinstance(scenario, str) else ""


def check_provenance(path, scenario):
    """Refuse (OutputError) to replace a result at ``path`` written by another
    scenario file than ``scenario`` (or of unknown origin)."""
    found = provenance(path)
    if found is None or found == str(scenario):
        return
    origin = f"a result of {found}" if found else "a result of unknown origin"
    raise OutputError(f"{output_paths(path)[0]}: holds {origin}, not of {scenario}; "
                      "pass --output-file, or --force to replace it")


@contextlib.contextmanager
def _signals_held():
    """SIGINT and SIGTERM wait until the block ends, then the first that came arrives
    as usual. Python runs signal handlers in the main thread, whichever thread the
    system hands the signal to (a process with threads: tqdm's monitor, a Dask
    worker's, pytest-xdist's), so it is the handlers that wait, not the signal mask;
    off the main thread no handler can interrupt the block at all."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    arrived = []
    previous = {}
    for signum in (signal.SIGINT, signal.SIGTERM):
        if signal.getsignal(signum) is not None:      # None: a handler not of Python's
            previous[signum] = signal.signal(signum, lambda n, _: arrived.append(n))
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        if arrived:
            signal.raise_signal(arrived[0])


@contextlib.contextmanager
def _folder_lock(folder, name):
    """An exclusive flock on ``folder`` (or, where a folder cannot be locked, on a
    hidden lock file in it) for the block; none where fcntl does not exist."""
    try:
        import fcntl
    except ImportError:
        yield
        return
    fd = None
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        fcntl.flock(fd, fcntl.LOCK_EX)
    except OSError:
        if fd is not None:
            os.close(fd)
        fd = os.open(folder / f".{name}.lock", os.O_RDWR | os.O_CREAT, 0o644)
        fcntl.flock(fd, fcntl.LOCK_EX)
    try:
        yield
    finally:
        os.close(fd)          # closing releases the lock


def _umask():
    mask = os.umask(0o22)
    os.umask(mask)
    return mask


def _settle(path):
    """A written file flushed to disk, with the permissions a new file gets."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
    os.chmod(path, 0o666 & ~_umask())


def _write_temporary(folder, name, fill):
    """A new file in ``folder`` filled by ``fill(path)``, flushed to disk; its path."""
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{name}.{tag()}.", suffix=".tmp")
    os.close(fd)
    try:
        fill(tmp)
        _settle(tmp)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return tmp


def _conflict_path(csv):
    for n in range(1, 10_000):
        candidate = csv.with_name(f"{csv.stem}.{os.getpid()}-{n}{csv.suffix}")
        if not candidate.exists() and not candidate.with_suffix(".json").exists():
            return candidate
    raise OutputError(f"{csv}: no free name for a copy beside it")


def column_types(result):
    """{column: "Real" | "Integer" | "Boolean" | "String" | an FMI 3.0 type name
    (Float32, Int8 ... UInt64, Binary)} of a result (or of its dtype), as the JSON
    beside its CSV lists them (an Enumeration's values are Integers)."""
    dtype = getattr(result, "dtype", result)
    return {name: column_fmi_type(dtype[name]) for name in dtype.names}


def _refuse_own_metadata(csv, meta):
    if csv.suffix.lower() == ".json" or _same(csv, meta):
        raise OutputError(f"{csv}: the CSV would be its own metadata file {meta.name}; "
                          "give a .csv name")


def _write_failure(path, e):
    """The OutputError of a result that could not be written (``e``, an OSError)."""
    return OutputError(f"{path}: cannot write the result: {e.strerror or e}; nothing "
                       f"there was replaced")


class ResultFile:
    """A result written as the run goes (a sink of :class:`Recorder`): the rows go,
    a chunk at a time, into a temporary file in the output's folder (CSV, or Parquet
    for a ``.parquet`` path), and :meth:`commit` renames it into place with the JSON
    beside it. Until then the file there is the old one; a run that stopped early is
    committed as any other (its rows so far); :meth:`discard` (or leaving the
    ``with`` block without a commit) removes the temporary file. A failure to write
    (a full disk, the file-size limit) is an OutputError naming the file, kept in
    :attr:`failure`, and nothing there is replaced."""

    def __init__(self, path):
        self.path, self.meta = output_paths(path)
        _refuse_own_metadata(self.path, self.meta)
        self.parquet = self.path.suffix.lower() == ".parquet"
        self.dtype = self.format = self.failure = None
        self.done = False
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise OutputError(f"{self.path}: cannot make the folder {self.path.parent}: "
                              f"{e.strerror}") from None
        try:
            fd, self.tmp = tempfile.mkstemp(dir=self.path.parent,  # tag: leftovers.py
                                            prefix=f".{self.path.name}.{tag()}.",
                                            suffix=".tmp")
            os.close(fd)
        except OSError as e:
            self._failed(e)

    def _failed(self, e):
        self.failure = _write_failure(self.path, e)
        raise self.failure from None

    def begin(self, dtype):
        self.dtype = dtype
        try:
            self.format = (_ParquetFormat if self.parquet else _CsvFormat)(self.tmp, dtype)
        except OSError as e:
            self._failed(e)

    def write(self, chunk):
        if self.failure:
            raise self.failure
        try:
            self.format.write(chunk)
        except OSError as e:
            self._failed(e)

    def _close(self):
        if self.format is not None:
            format, self.format = self.format, None
            format.close()

    def discard(self):
        with contextlib.suppress(Exception):
            self._close()
        with contextlib.suppress(OSError):
            os.unlink(self.tmp)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if not self.done:
            self.discard()
        return False

    def commit(self, metadata, replace_other=True):
        """The result and its JSON (``metadata`` with the columns' types and the
        software versions) in place; returns both paths. Atomic per file, the pair
        under an exclusive lock of the folder, SIGINT/SIGTERM held back meanwhile.
        With ``replace_other=False`` a result there that another scenario
        (``metadata["scenario"]``) wrote is kept: this one goes to
        ``<stem>.<pid>-<n>.csv`` and WriteConflict says so."""
        if self.failure:
            raise self.failure
        csv, meta = self.path, self.meta
        text = json.dumps({**metadata, "columns": column_types(self.dtype),
                           "versions": versions()}, indent=2, default=str)
        conflict = None
        with _signals_held():
            try:
                with _folder_lock(csv.parent, csv.name):
                    if not replace_other:
                        try:
                            check_provenance(csv, metadata.get("scenario"))
                        except OutputError as e:
                            conflict = str(e).split(";")[0]
                            csv, meta = output_paths(_conflict_path(csv))
                    self._put_in_place(csv, meta, text)
            except OSError as e:
                raise _write_failure(csv, e) from None
        if conflict:
            raise WriteConflict(f"{conflict}, written meanwhile; this run's result is in "
                                f"{csv} and {meta}", (csv, meta))
        return csv, meta

    def _put_in_place(self, csv, meta, text):
        for p in (csv, meta):
            if p.is_dir():
                raise OutputError(f"{p}: is a folder, not a file")
        self._close()
        _settle(self.tmp)
        tmp_meta = _write_temporary(meta.parent, meta.name,
                                    lambda t: Path(t).write_text(text, encoding="utf-8"))
        try:
            os.replace(self.tmp, csv)
            self.done = True
            os.replace(tmp_meta, meta)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp_meta)
            raise


def write(path, result, metadata, replace_other=True):
    """``path`` (CSV, or Parquet for a .parquet name) and ``path`` with suffix .json
    of a whole result at once, as :class:`ResultFile` writes a streamed one; returns
    both paths. A failure to write is an OutputError naming the file; what was there
    before is left as it was."""
    with _signals_held(), ResultFile(path) as f:
        f.begin(result.dtype)
        f.write(result)
        return f.commit(metadata, replace_other)


def numeric(result):
    """The result's numeric columns as float64 (Integers, Enumerations and Booleans
    converted), without its String columns: what a figure can draw."""
    names = [n for n in result.dtype.names if result.dtype[n].kind in "fiub"]
    out = np.empty(result.shape, [(n, np.float64) for n in names])
    for n in names:
        out[n] = result[n]
    return out


def unqualified(result):
    """The result with columns renamed from "component.variable" to "variable" (the
    port names plots and metrics use); refuses names that would collide. Without a
    String column it is a view of the result's rows (no copy: a long run's report
    holds them once), with a dtype of its own."""
    names = [n.partition(".")[2] or n for n in result.dtype.names]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise ValueError(f"variables {dup} exist in several components")
    # a dtype of its own: numpy shares the dtype object between an array and its
    # copies, so renaming the copy's fields would rename the caller's too
    d = result.dtype
    if d.hasobject:                 # a String column: numpy views no object fields
        out = np.empty(result.shape, [(n, d.fields[o][0]) for n, o in zip(names, d.names)])
        for n, o in zip(names, d.names):
            out[n] = result[o]
        return out
    renamed = np.dtype({"names": names, "formats": [d.fields[n][0] for n in d.names],
                        "offsets": [d.fields[n][1] for n in d.names],
                        "itemsize": d.itemsize})
    return result.view(renamed)
