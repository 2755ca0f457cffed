"""Unpacking archives we did not write (SSPs, FMUs) without trusting them.

- :func:`private_folder` makes a fresh folder of our own (``mkdtemp``: a random name,
  mode 0700), removed when the ``with`` block ends on every path (success, error,
  Ctrl-C), or by :meth:`PrivateFolder.cleanup`, or at the latest when the object is
  garbage collected. Nothing is ever reused from an earlier run.
- :func:`check_members` reads only the archive's central directory and refuses it
  before anything is written: absolute names, ``..`` components, backslashes, drive
  letters, symbolic links and other non-regular files, duplicate names, encrypted
  members, more than ``limits.max_members`` members, a member larger than
  ``limits.max_member_bytes`` or a total larger than ``limits.max_total_bytes``.
- :func:`safe_extract` writes the checked members into a folder, counting the bytes
  actually decompressed (a header that lies about a size does not get past the caps),
  creating each file with ``O_EXCL | O_NOFOLLOW`` so nothing planted in the folder is
  followed or overwritten. Each refusal is an :class:`ArchiveError`: one line naming
  the archive and the member.
- :func:`inside` resolves a relative reference found in an archive's own files (an
  SSP component's ``source``, an ``.ssv`` file) and refuses one that leaves the
  folder, with the same message whether or not something exists outside.

The caps (defaults below) can be raised for big FMUs with the environment variables
``ASTFTSMC_MAX_MEMBER_MB``, ``ASTFTSMC_MAX_TOTAL_MB`` and ``ASTFTSMC_MAX_MEMBERS``.
"""

import os
import shutil
import stat
import tempfile
import weakref
import zipfile
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from .errors import ScenarioError

MB = 1024 * 1024


class ArchiveError(ScenarioError):
    """An archive refused, or a reference leaving it: one line naming both."""


@dataclass(frozen=True)
class Limits:
    max_members: int = 10_000
    max_member_bytes: int = 100 * MB
    max_total_bytes: int = 500 * MB

    @classmethod
    def from_environment(cls):
        """The defaults, or what ASTFTSMC_MAX_MEMBER_MB / _TOTAL_MB / _MEMBERS say."""
        default = cls()

        def read(name, fallback, scale):
            text = os.environ.get(name)
            if text is None:
                return fallback
            try:
                value = int(text)
            except ValueError:
                raise ArchiveError(f"environment variable {name}={text!r} is not a "
                                   f"whole number") from None
            if value < 1:
                raise ArchiveError(f"environment variable {name}={text!r} must be >= 1")
            return value * scale
        return cls(read("ASTFTSMC_MAX_MEMBERS", default.max_members, 1),
                   read("ASTFTSMC_MAX_MEMBER_MB", default.max_member_bytes, MB),
                   read("ASTFTSMC_MAX_TOTAL_MB", default.max_total_bytes, MB))


def _mb(n):
    return f"{n / MB:.0f} MB" if n >= MB else f"{n} bytes"


class PrivateFolder:
    """A fresh mkdtemp folder (mode 0700) that :meth:`cleanup` removes; a context
    manager; removed at garbage collection too, and cleanup may be called twice."""

    def __init__(self, prefix="astftsmc-"):
        self.path = Path(tempfile.mkdtemp(prefix=prefix))
        os.chmod(self.path, 0o700)
        self._finalizer = weakref.finalize(self, shutil.rmtree, str(self.path),
                                           ignore_errors=True)

    def cleanup(self):
        self._finalizer()

    @property
    def removed(self):
        return not self._finalizer.alive

    def __enter__(self):
        return self.path

    def __exit__(self, *exc):
        self.cleanup()
        return False

    def __fspath__(self):
        return str(self.path)

    def __repr__(self):
        return f"PrivateFolder({str(self.path)!r})"


def private_folder(prefix="astftsmc-"):
    """``with private_folder() as path:`` a new private folder, removed afterwards."""
    return PrivateFolder(prefix)


def _bad_name(name):
    """Why a member name is unsafe, or None."""
    if not name or "\x00" in name:
        return "has an empty or NUL name"
    if "\\" in name:
        return "has a backslash in its name"
    if name.startswith("/") or (len(name) > 1 and name[1] == ":"):
        return "has an absolute path"
    parts = PurePosixPath(name).parts
    if ".." in parts:
        return "has a '..' component"
    return None


def _kind(info):
    """'file', 'dir', or a description of what else the member is."""
    mode = info.external_attr >> 16
    if info.create_system == 3 and mode:          # made on Unix: st_mode is stored
        fmt = stat.S_IFMT(mode)
        if fmt == stat.S_IFLNK:
            return "a symbolic link"
        if fmt not in (0, stat.S_IFREG, stat.S_IFDIR):
            return "a special file (device, FIFO or socket)"
    return "dir" if info.is_dir() else "file"


def check_members(archive, zip_file, limits=None):
    """The members of an open ZipFile, refused (ArchiveError) unless every one is a
    plain file or folder with a safe relative name, within the caps."""
    limits = limits or Limits.from_environment()
    infos = zip_file.infolist()
    if len(infos) > limits.max_members:
        raise ArchiveError(f"{archive}: {len(infos)} members, more than the cap of "
                           f"{limits.max_members} (ASTFTSMC_MAX_MEMBERS)")
    seen, total = set(), 0
    for info in infos:
        name = info.filename
        why = _bad_name(name)
        if why:
            raise ArchiveError(f"{archive}: member {name!r} {why}; refused")
        kind = _kind(info)
        if kind not in ("file", "dir"):
            raise ArchiveError(f"{archive}: member {name!r} is {kind}; refused")
        if info.flag_bits & 0x1:
            raise ArchiveError(f"{archive}: member {name!r} is encrypted; refused")
        key = name.rstrip("/")
        if key in seen:
            raise ArchiveError(f"{archive}: member {name!r} appears twice; refused")
        seen.add(key)
        if info.file_size > limits.max_member_bytes:
            raise ArchiveError(f"{archive}: member {name!r} unpacks to "
                               f"{_mb(info.file_size)}, more than the cap of "
                               f"{_mb(limits.max_member_bytes)} (ASTFTSMC_MAX_MEMBER_MB)")
        total += info.file_size
        if total > limits.max_total_bytes:
            raise ArchiveError(f"{archive}: unpacks to more than the cap of "
                               f"{_mb(limits.max_total_bytes)} in all (at member "
                               f"{name!r}; ASTFTSMC_MAX_TOTAL_MB)")
    return infos


def check_archive(zip_path, limits=None):
    """Open ``zip_path`` and check its members without extracting; returns the names."""
    try:
        with zipfile.ZipFile(zip_path) as z:
            return [i.filename for i in check_members(zip_path, z, limits)]
    except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, EOFError,
            UnicodeDecodeError, ValueError) as e:
        if isinstance(e, ArchiveError):
            raise
        raise ArchiveError(f"{zip_path}: not a readable zip archive: {e}") from None


_CHUNK = 1 << 20


def _open_new(path, mode):
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) \
        | getattr(os, "O_CLOEXEC", 0)
    return os.open(path, flags, mode)


def safe_extract(zip_path, into_dir, limits=None):
    """Unpack the archive at ``zip_path`` into the folder ``into_dir`` (existing,
    ideally fresh from :func:`private_folder`) after :func:`check_members`; returns
    ``into_dir`` as a Path. Raises ArchiveError naming the archive and member."""
    limits = limits or Limits.from_environment()
    into = Path(into_dir)
    if into.is_symlink() or not into.is_dir():
        raise ArchiveError(f"{zip_path}: cannot unpack into {into}: not a folder")
    root = into.resolve()
    try:
        with zipfile.ZipFile(zip_path) as z:
            infos = check_members(zip_path, z, limits)
            total = 0
            for info in infos:
                parts = [p for p in PurePosixPath(info.filename).parts if p not in ("", ".")]
                if not parts:
                    continue
                target = root.joinpath(*parts)
                folders = parts if info.is_dir() else parts[:-1]
                current = root
                for part in folders:          # each folder made by us, never followed
                    current = current / part
                    try:
                        os.mkdir(current, 0o700)
                    except FileExistsError:
                        if current.is_symlink() or not current.is_dir():
                            raise ArchiveError(f"{zip_path}: member {info.filename!r}: "
                                               f"{part!r} is not a folder; refused") from None
                if info.is_dir():
                    continue
                executable = (info.external_attr >> 16) & 0o111
                try:
                    fd = _open_new(target, 0o700 if executable else 0o600)
                except FileExistsError:
                    raise ArchiveError(f"{zip_path}: member {info.filename!r} is already "
                                       f"there; refused") from None
                written = 0
                with os.fdopen(fd, "wb") as out, z.open(info) as src:
                    while True:
                        chunk = src.read(_CHUNK)
                        if not chunk:
                            break
                        written += len(chunk)
                        total += len(chunk)
                        if written > limits.max_member_bytes:
                            raise ArchiveError(
                                f"{zip_path}: member {info.filename!r} unpacks to more "
                                f"than the cap of {_mb(limits.max_member_bytes)} "
                                f"(ASTFTSMC_MAX_MEMBER_MB)")
                        if total > limits.max_total_bytes:
                            raise ArchiveError(
                                f"{zip_path}: unpacks to more than the cap of "
                                f"{_mb(limits.max_total_bytes)} in all (at member "
                                f"{info.filename!r}; ASTFTSMC_MAX_TOTAL_MB)")
                        out.write(chunk)
    except ArchiveError:
        raise
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, UnicodeDecodeError,
            ValueError, NotImplementedError, RuntimeError) as e:
        raise ArchiveError(f"{zip_path}: not a readable zip archive: "
                           f"{' '.join(str(e).split())}") from None
    except OSError as e:
        raise ArchiveError(f"{zip_path}: cannot unpack: {e.strerror or e}") from None
    return into


def inside(folder, reference, where, what="path"):
    """``folder / reference`` if it stays inside ``folder`` (lexically and after
    resolving links), else ArchiveError. The message is the same whether or not a
    file exists where the reference points, and nothing outside is opened."""
    text = reference if isinstance(reference, str) else ""
    refused = ArchiveError(f"{where}: {what} {reference!r} is not a relative path "
                           "inside the archive; refused")
    if not text or "\x00" in text or "\\" in text or text.startswith("/") or \
            (len(text) > 1 and text[1] == ":") or ":" in text.split("/")[0]:
        raise refused                      # absolute, a drive, or a URI scheme
    if ".." in PurePosixPath(text).parts:
        raise refused
    root = Path(folder).resolve()
    target = (root / text).resolve()
    if target != root and root not in target.parents:
        raise refused                      # through a symbolic link inside the folder
    return target
