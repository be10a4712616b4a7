"""Writing results all or nothing: a reader never sees a half-written file or a mixed result set.

:func:`result_dir` is the one way the package writes a set of result files.  Everything goes
into a hidden staging directory next to the destination (``.DIR.staging-XXXX`` in DIR's
parent); only when the whole set is complete is it published with one ``rename``: onto a
missing or empty ``DIR`` directly, over a previous set by renaming the old ``DIR`` aside
first (``.DIR.old-XXXX``, removed afterwards).  A reader sees the old set, nothing, or the new
set, never a mix.  On an error or an interruption the staging directory (and any parent
folder created for it) is removed and the file system is left as it was.

:func:`check_out_dir` validates a destination before any work: it refuses an empty path, a
path part longer than the file system allows, a file, an unwritable place, files pendubot
did not write, and (unless ``force``) the results of another command (see
:data:`RESULT_KINDS`); a previous set of the same command is replaced whole.
"""

from __future__ import annotations

import contextlib
import errno
import io
import json
import math
import os
import secrets
import shutil
import signal
import tempfile
import threading
import tomllib
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from .errors import PendubotError, show

__all__ = ["result_dir", "StagedDir", "check_out_dir", "results_kind", "RESULT_KINDS", "atomic_write_text",
           "write_json", "write_csv", "prepare_out_dir", "temporary_file", "read_toml",
           "signals_deferred", "json_text", "csv_text"]

#: Command -> the file that marks a result set as that command's.
RESULT_KINDS: dict[str, str] = {
    "montecarlo": "campaign.json",
    "reproduce": "report.md",
    "compare": "compare.json",
    "robustness": "robustness.json",
    "analyze": "analysis.json",
    "simulate": "trajectory.csv",
    "leaderboard": "score.json",
}
#: What pendubot writes into a result set: files with these suffixes (the animations of
#: ``reproduce`` and ``compare --animate`` among them), these sub-folders.
_RESULT_SUFFIXES = (".csv", ".json", ".md", ".png", ".gif", ".mp4")
_RESULT_FOLDERS = ("chunks",)
_NAME_MAX = 255


def read_toml(path: str | os.PathLike, what: str) -> dict:
    """Read a TOML file; every failure is a :class:`PendubotError` naming ``what`` file."""
    if not isinstance(path, (str, os.PathLike)):
        raise PendubotError(f"{what} file must be a path, got {show(path)}")
    if str(path) == "":
        raise PendubotError(f"{what} file must not be an empty path")
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise PendubotError(f"{what} file not found: {path}") from None
    except IsADirectoryError:
        raise PendubotError(f"{what} file {path} is a directory") from None
    except OSError as exc:
        raise PendubotError(f"cannot read {what} file {path}: {exc.strerror or exc}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise PendubotError(f"{what} file {path} is not valid TOML: {exc}") from None


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM until the block ends (a publication is never cut in two).

    The handlers are swapped for ones that only note the signal, which is raised again once the
    old handlers are back.  (A thread's signal mask would not do: a signal sent to the process
    goes to any thread that does not block it, and Python then runs the handler in the main
    thread anyway.)
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    noted: list[int] = []

    def note(signum: int, _frame: object) -> None:
        noted.append(signum)

    old = {s: signal.signal(s, note) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, signal.SIG_DFL if handler is None else handler)
        if noted:
            signal.raise_signal(noted[0])


@contextlib.contextmanager
def temporary_file(path: str | os.PathLike, suffix: str = "") -> Iterator[Path]:
    """A temporary file next to ``path`` that replaces ``path`` atomically if the block succeeds.

    The file gets the permissions of an ordinary new file (``0o666`` less the umask), not the
    ``0o600`` of ``mkstemp``; on an error it is removed and ``path`` is left as it was.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name[:100]}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    try:
        os.chmod(tmp, 0o666 & ~_umask())
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _is_ours(entry: Path) -> bool:
    name = entry.name
    if name.startswith(".") and (".staging-" in name or name.startswith(".staging-")):
        return True  # a leftover of an interrupted write
    if entry.is_dir() and not entry.is_symlink():
        return name in _RESULT_FOLDERS
    return entry.is_file() and name.endswith(_RESULT_SUFFIXES)


def results_kind(path: str | os.PathLike) -> str | None:
    """The command whose results ``path`` holds (:data:`RESULT_KINDS`), else None."""
    path = Path(path)
    for kind, marker in RESULT_KINDS.items():
        if (path / marker).is_file():
            return kind
    return None


def _check_parts(path: Path, raw: str) -> None:
    for part in path.parts:
        size = len(os.fsencode(part))
        if size > _NAME_MAX:
            raise PendubotError(f"output path {show(raw)} has a part of {size} bytes; the file "
                                f"system allows {_NAME_MAX}")
    if len(os.fsencode(str(path))) > 4000:
        raise PendubotError(f"output path {show(raw)} is longer than 4000 bytes")


def check_out_dir(out: str | os.PathLike | None, kind: str, *, force: bool = False) -> Path:
    """Validate the destination of a result set of command ``kind``; returns its absolute path.

    Nothing is created.  Refused (:class:`PendubotError`): ``None`` or ``""``, a path part
    longer than 255 bytes, an existing file, the current directory or one of its parents, a
    folder holding files pendubot did not write, a place that is not writable, and, unless
    ``force``, a folder holding the results of another command than ``kind``.
    """
    if kind not in RESULT_KINDS:
        raise ValueError(f"unknown result kind {kind!r}")  # a bug, not bad input
    if out is None or not isinstance(out, (str, os.PathLike)):
        raise PendubotError(f"output directory must be a path, got {show(out)}")
    raw = os.fspath(out)
    if isinstance(raw, bytes):
        raw = os.fsdecode(raw)
    if raw.strip() == "":
        raise PendubotError("output directory must not be empty ('')")
    if "\x00" in raw:
        raise PendubotError(f"output directory {show(raw)} contains a NUL character")
    path = Path(os.path.abspath(raw))
    _check_parts(path, raw)
    if path.is_symlink():
        path = Path(os.path.realpath(path))
    if path.parent == path:
        raise PendubotError(f"cannot write results into the root directory {path}")
    cwd = Path(os.getcwd())
    if path == cwd or path in cwd.parents:
        raise PendubotError(f"output directory {raw} is the current directory or one of its "
                            "parents; name a new folder")
    try:
        exists = path.exists()
        if exists and not path.is_dir():
            raise PendubotError(f"output path {raw} exists and is not a directory")
        entries = sorted(path.iterdir()) if exists else []
    except PermissionError:
        raise PendubotError(f"output directory {raw} is not readable") from None
    except OSError as exc:
        raise PendubotError(f"cannot use output directory {raw}: {exc.strerror or exc}") from None
    if entries:
        foreign = [e.name for e in entries if not _is_ours(e)]
        if foreign:
            raise PendubotError(
                f"output directory {raw} holds files pendubot did not write "
                f"({', '.join(show(n, 40) for n in foreign[:3])}"
                f"{', ...' if len(foreign) > 3 else ''}); choose another directory")
        found = results_kind(path)
        if found != kind and not force:
            what = (f"the results of 'pendubot {found}'" if found is not None
                    else "other result files")
            raise PendubotError(f"output directory {raw} holds {what}; pass --force to replace "
                                "them whole or choose another directory")
    if exists and not os.access(path, os.W_OK | os.X_OK):
        raise PendubotError(f"output directory {raw} is not writable")
    base = path.parent
    while not base.exists():
        base = base.parent
    if not base.is_dir():
        raise PendubotError(f"cannot create output directory {raw}: {base} is a file")
    if not os.access(base, os.W_OK | os.X_OK):
        raise PendubotError(f"cannot create output directory {raw}: {base} is not writable")
    return path


def prepare_out_dir(out: str | os.PathLike) -> Path:
    """Create ``out`` if needed and check that it is a writable directory (campaign folders)."""
    if out is None or not isinstance(out, (str, os.PathLike)) or os.fspath(out) in ("", b""):
        raise PendubotError(f"output directory must be a non-empty path, got {show(out)}")
    path = Path(out)
    _check_parts(Path(os.path.abspath(path)), os.fspath(out))
    if path.exists() and not path.is_dir():
        raise PendubotError(f"output path {path} exists and is not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PendubotError(f"cannot create output directory {path}: {exc.strerror}") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise PendubotError(f"output directory {path} is not writable")
    return path


def _make_parents(path: Path) -> list[Path]:
    """Create the missing ancestors of ``path``; return them, deepest first (for undoing)."""
    missing = []
    p = path
    while not p.exists():
        missing.append(p)
        p = p.parent
    for p in reversed(missing):
        p.mkdir()
    return missing


def _remove_empty(folders: list[Path]) -> None:
    for p in folders:
        with contextlib.suppress(OSError):
            p.rmdir()


def _publish(stage: Path, dest: Path) -> None:
    """Put ``stage`` in the place of ``dest`` by renames (``dest`` missing, empty or a set)."""
    os.chmod(stage, 0o777 & ~_umask())
    try:
        os.rename(stage, dest)  # dest missing, or an empty folder: one atomic step
        return
    except OSError as exc:
        if exc.errno not in (errno.ENOTEMPTY, errno.EEXIST):
            raise
    old = dest.parent / f".{dest.name[:200]}.old-{secrets.token_hex(4)}"
    os.rename(dest, old)
    try:
        os.rename(stage, dest)
    except BaseException:
        os.rename(old, dest)
        raise
    shutil.rmtree(old, ignore_errors=True)


class StagedDir:
    """A result set being written: :attr:`path` is the staging folder, :meth:`publish` puts it
    in the place of the destination (:func:`result_dir` in two steps, for a writer that
    publishes early and keeps writing in place, such as a Monte Carlo campaign).

    Use as a context manager: leaving the block unpublished (an error, an interruption)
    removes the staging folder and any parent folder created for it.
    """

    def __init__(self, out: str | os.PathLike, kind: str, *, force: bool = False) -> None:
        self.out = out
        self.kind = kind
        self.force = force
        self.dest = check_out_dir(out, kind, force=force)
        self.published = False
        self._created: list[Path] = []
        try:
            self._created = _make_parents(self.dest.parent)
            self.path = Path(tempfile.mkdtemp(prefix=f".{self.dest.name[:200]}.staging-",
                                              dir=self.dest.parent))
        except OSError as exc:
            _remove_empty(self._created)
            raise PendubotError(f"cannot write into {self.dest.parent}: "
                                f"{exc.strerror or exc}") from None

    def publish(self) -> Path:
        """Put the staged set in the place of the destination (renames only); returns it."""
        try:
            with signals_deferred():
                check_out_dir(self.dest, self.kind, force=self.force)  # still ours to replace?
                _publish(self.path, self.dest)
                self.published = True  # before a held signal is raised again
        except OSError as exc:
            raise PendubotError(f"cannot write results into {os.fspath(self.out)}: "
                                f"{exc.strerror or exc}") from None
        return self.dest

    def discard(self) -> None:
        """Remove the staging folder (and parents created for it) unless published."""
        if not self.published:
            shutil.rmtree(self.path, ignore_errors=True)
            _remove_empty(self._created)

    def __enter__(self) -> "StagedDir":
        return self

    def __exit__(self, *exc_info) -> None:
        self.discard()


@contextlib.contextmanager
def result_dir(out: str | os.PathLike, kind: str, *, force: bool = False) -> Iterator[Path]:
    """Stage a result set of command ``kind`` for ``out``; publish it whole if the block succeeds.

    Yields the staging directory; write files (and sub-directories) into it.  ``out`` is
    checked by :func:`check_out_dir` first (``force`` replaces another command's results).
    Every ``OSError`` (a full disk, a name too long, ...) becomes a :class:`PendubotError`; on
    any error or interruption nothing is left behind.
    """
    with StagedDir(out, kind, force=force) as staged:
        try:
            yield staged.path
        except OSError as exc:
            raise PendubotError(f"cannot write results into {os.fspath(out)}: "
                                f"{exc.strerror or exc}") from None
        staged.publish()


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file in the same directory."""
    with temporary_file(path) as tmp:
        tmp.write_text(text, encoding="utf-8", newline="")
    return Path(path)


def _json_value(v: Any, where: str) -> Any:
    """``v`` as plain JSON types (non-finite floats as None); anything else is refused."""
    if v is None or isinstance(v, (bool, str)):
        return v
    if isinstance(v, np.bool_):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        f = float(v)
        return f if math.isfinite(f) else None
    if isinstance(v, dict):
        return {str(k): _json_value(x, f"{where}.{k}") for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_json_value(x, f"{where}[{i}]") for i, x in enumerate(v)]
    if isinstance(v, np.ndarray) and v.dtype.kind in "biuf":
        return _json_value(v.tolist(), where)
    raise PendubotError(f"cannot write {where} to JSON: {type(v).__name__} {show(v)} is not a "
                        "JSON value")


def json_text(data, where: str = "data") -> str:
    """``data`` as indented JSON text (NaN and infinities as null), as :func:`write_json` writes
    it; a value JSON cannot represent is a :class:`PendubotError` naming ``where`` it is."""
    return json.dumps(_json_value(data, where), indent=2, allow_nan=False) + "\n"


def write_json(path: str | os.PathLike, data) -> Path:
    """Write ``data`` as indented JSON (NaN and infinities written as null), atomically.

    Raises
    ------
    PendubotError
        If ``data`` holds a value JSON cannot represent (a complex number, an object); the
        message names where, and nothing is written.
    """
    return atomic_write_text(path, json_text(data, Path(path).stem))


def csv_text(header: list[str] | tuple[str, ...], rows: np.ndarray) -> str:
    """A float table with a header as CSV text, full double precision (``%.17g`` round-trips)."""
    rows = np.asarray(rows, dtype=np.float64)
    buf = io.StringIO(newline="")
    np.savetxt(buf, rows, fmt="%.17g", delimiter=",", header=",".join(header), comments="")
    return buf.getvalue()


def write_csv(path: str | os.PathLike, header: list[str] | tuple[str, ...], rows: np.ndarray) -> Path:
    """Write a float table with a header, full double precision (``%.17g`` round-trips), atomically."""
    return atomic_write_text(path, csv_text(header, rows))
