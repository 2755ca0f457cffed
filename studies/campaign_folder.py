"""A campaign's output folder: owned, locked, its parts checked before they merge.

The folder is ours when it holds :data:`MARKER` (written by the first campaign run
there, with the campaign's hash and columns) or is new or empty. A folder with other
content is refused, so a user's own files are never overwritten. While a campaign
runs it holds an exclusive ``flock`` of :data:`LOCK`: a second campaign into the same
folder is refused, not interleaved. Every part carries the campaign's hash in its
Parquet metadata; a part of another campaign, with other columns, or unreadable is
refused by name, with what to do.
"""

import fcntl
import hashlib
import json
import os
import time
from pathlib import Path

#: The file that says the folder is a campaign's (JSON: hash and columns).
MARKER = ".astftsmc-campaign"
#: The file a running campaign holds locked.
LOCK = ".astftsmc-campaign.lock"
#: The key of the campaign's hash in every Parquet file's metadata.
HASH_KEY = b"astftsmc.campaign"


def campaign_hash(text):
    """The hash of a campaign file's text: which campaign a folder or part is of."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


class FolderError(ValueError):
    """An output folder that is not this campaign's to write: one line."""


class CampaignFolder:
    """``out`` taken for the campaign of ``text`` whose table has ``schema``: locked
    until :meth:`close`. ``resume``: rows already there are kept and continued."""

    def __init__(self, out, text, schema, resume):
        self.out, self.text = Path(out), text
        self.hash = campaign_hash(text)
        self.schema = schema.with_metadata({HASH_KEY: self.hash.encode()})
        self.parts = self.out / "parts"
        self.table_path = self.out / "results.parquet"
        try:
            self.out.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise FolderError(f"{self.out}: cannot make the output folder: "
                              f"{e.strerror or e}") from None
        self._lock = self._take_lock()
        try:
            self._check_owner(resume)
        except BaseException:
            self.close()
            raise

    def _take_lock(self):
        fd = os.open(self.out / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            os.close(fd)
            raise FolderError(f"{self.out}: another campaign is writing there now "
                              f"(pid {holder}): wait for it to end, or use another "
                              f"--output") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        return fd

    def _check_owner(self, resume):
        marker = self.out / MARKER
        if not marker.exists():
            foreign = sorted(p.name for p in self.out.iterdir() if p.name != LOCK)
            if foreign:
                raise FolderError(
                    f"{self.out}: holds files no campaign wrote ({', '.join(foreign[:3])}"
                    + (", ..." if len(foreign) > 3 else "") + "): use an empty or new "
                    f"--output")
            return
        try:
            stored = json.loads(marker.read_text(encoding="utf-8"))["campaign"]
        except (OSError, ValueError, KeyError, TypeError):
            raise FolderError(f"{marker}: unreadable; if the folder is a campaign's, "
                              f"remove that file's folder or use another --output") \
                from None
        if stored != self.hash:
            raise FolderError(f"{self.out}: was made by another campaign file (its "
                              f"campaign.toml differs from this one); use another "
                              f"--output")
        if self.has_rows() and not resume:
            raise FolderError(f"{self.out}: holds results of a campaign already; "
                              f"--resume to continue it, or another --output")

    def has_rows(self):
        return self.table_path.exists() or (self.parts.is_dir()
                                            and any(self.parts.glob("part-*.parquet")))

    def prepare(self):
        """The marker, campaign.toml and parts/ written: the folder is ours now."""
        self.parts.mkdir(exist_ok=True)
        (self.out / "campaign.toml").write_text(self.text, encoding="utf-8")
        (self.out / MARKER).write_text(json.dumps(
            {"campaign": self.hash, "columns": self.schema.names}) + "\n",
            encoding="utf-8")

    def tables(self):
        """Every table of rows there (the merged one and the parts), each checked."""
        paths = [self.table_path] if self.table_path.exists() else []
        if self.parts.is_dir():
            paths += sorted(self.parts.glob("part-*.parquet"))
        return [self._read(p) for p in paths]

    def _read(self, path):
        import pyarrow as pa
        import pyarrow.parquet as pq
        fix = f"move it out of {path.parent} (or use another --output)"
        try:
            table = pq.read_table(path)
        except (OSError, pa.ArrowException) as e:
            raise FolderError(f"{path}: not a readable Parquet file ("
                              f"{' '.join(str(e).split())[:120]}): remove it and "
                              f"--resume to run its runs again") from None
        found = (table.schema.metadata or {}).get(HASH_KEY, b"").decode()
        if found != self.hash:
            raise FolderError(f"{path}: rows of another campaign (hash "
                              f"{found[:12] or 'none'}, this campaign's "
                              f"{self.hash[:12]}): {fix}")
        if table.schema.remove_metadata() != self.schema.remove_metadata():
            names, mine = set(table.schema.names), set(self.schema.names)
            what = ", ".join([f"missing {n}" for n in sorted(mine - names)]
                             + [f"extra {n}" for n in sorted(names - mine)]) \
                or "the column types differ"
            raise FolderError(f"{path}: its columns are not this campaign's ({what}): "
                              f"{fix}")
        return table

    def write_part(self, table):
        """``table`` as the next part, whole or not at all."""
        import pyarrow.parquet as pq
        k = len(list(self.parts.glob("part-*.parquet")))
        while (self.parts / f"part-{k:05d}.parquet").exists():
            k += 1
        tmp = self.parts / f".part-{k:05d}.tmp"
        pq.write_table(table, tmp)
        os.replace(tmp, self.parts / f"part-{k:05d}.parquet")

    def write_table(self, table):
        """``table`` as results.parquet (atomically), the parts removed."""
        import pyarrow.parquet as pq
        tmp = self.out / ".results.parquet.tmp"
        pq.write_table(table.replace_schema_metadata(self.schema.metadata), tmp)
        os.replace(tmp, self.table_path)
        for p in self.parts.glob("part-*.parquet"):
            p.unlink()

    def close(self):
        if self._lock is not None:
            os.close(self._lock)        # the flock goes with its descriptor
            self._lock = None


class Rows:
    """Rows as runs finish, into parts of at most ``rows`` rows, written at least
    every ``seconds``."""

    def __init__(self, folder, rows, seconds):
        self.folder, self.rows, self.seconds = folder, rows, seconds
        self.buffer, self.flushed = [], time.monotonic()

    def add(self, row):
        self.buffer.append(row)
        if len(self.buffer) >= self.rows or \
                time.monotonic() - self.flushed > self.seconds:
            self.flush()

    def flush(self):
        import pyarrow as pa
        self.flushed = time.monotonic()
        if not self.buffer:
            return
        names = self.folder.schema.names
        self.folder.write_part(pa.Table.from_pylist(
            [{n: r.get(n) for n in names} for r in self.buffer], schema=self.folder.schema))
        self.buffer = []
