"""Writing results atomically: a reader never sees a half-written file or a partial result set.

:func:`result_dir` is the one way the package writes a set of result files: everything goes
into a hidden staging directory next to the destination, and only when the whole set is
complete is each file moved into place with ``os.replace`` (atomic on POSIX).  On an error
the staging directory is removed and the destination is left as it was.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import tempfile
import tomllib
from pathlib import Path
from typing import Iterator

import numpy as np

from .errors import PendubotError

__all__ = ["result_dir", "atomic_write_text", "write_json", "write_csv", "prepare_out_dir",
           "temporary_file", "read_toml", "json_text", "csv_text"]


def read_toml(path: str | os.PathLike, what: str) -> dict:
    """Read a TOML file; every failure is a :class:`PendubotError` naming ``what`` file."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise PendubotError(f"{what} file not found: {path}") from None
    except IsADirectoryError:
        raise PendubotError(f"{what} file {path} is a directory") from None
    except OSError as exc:
        raise PendubotError(f"cannot read {what} file {path}: {exc.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise PendubotError(f"{what} file {path} is not valid TOML: {exc}") from None


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def temporary_file(path: str | os.PathLike, suffix: str = "") -> Iterator[Path]:
    """A temporary file next to ``path`` that replaces ``path`` atomically if the block succeeds.

    The file gets the permissions of an ordinary new file (``0o666`` less the umask), not the
    ``0o600`` of ``mkstemp``; on an error it is removed and ``path`` is left as it was.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    try:
        os.chmod(tmp, 0o666 & ~_umask())
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def prepare_out_dir(out: str | os.PathLike) -> Path:
    """Create ``out`` if needed and check that it is a writable directory."""
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise PendubotError(f"output path {path} exists and is not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PendubotError(f"cannot create output directory {path}: {exc.strerror}") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise PendubotError(f"output directory {path} is not writable")
    return path


@contextlib.contextmanager
def result_dir(out: str | os.PathLike) -> Iterator[Path]:
    """Stage files for ``out``; move them all into ``out`` only if the block succeeds.

    Yields the staging directory; write files (and sub-directories) into it.
    """
    dest = prepare_out_dir(out)
    try:
        stage = Path(tempfile.mkdtemp(prefix=".staging-", dir=dest))
    except OSError as exc:
        raise PendubotError(f"cannot write into output directory {dest}: {exc.strerror}") from None
    try:
        yield stage
        for src in sorted(stage.rglob("*")):
            if src.is_file():
                target = dest / src.relative_to(stage)
                target.parent.mkdir(parents=True, exist_ok=True)
                os.replace(src, target)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file in the same directory."""
    with temporary_file(path) as tmp:
        tmp.write_text(text, encoding="utf-8", newline="")
    return Path(path)


def json_text(data) -> str:
    """``data`` as indented JSON text (NaN and inf written as null), as :func:`write_json` writes it."""

    def clean(v):
        if isinstance(v, dict):
            return {str(k): clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        if isinstance(v, np.ndarray):
            return clean(v.tolist())
        if isinstance(v, (np.floating, float)):
            f = float(v)
            return f if np.isfinite(f) else None
        if isinstance(v, np.integer):
            return int(v)
        if isinstance(v, np.bool_):
            return bool(v)
        return v

    return json.dumps(clean(data), indent=2) + "\n"


def write_json(path: str | os.PathLike, data) -> Path:
    """Write ``data`` as indented JSON (NaN written as null), atomically."""
    return atomic_write_text(path, json_text(data))


def csv_text(header: list[str] | tuple[str, ...], rows: np.ndarray) -> str:
    """A float table with a header as CSV text, full double precision (``%.17g`` round-trips)."""
    rows = np.asarray(rows, dtype=np.float64)
    buf = io.StringIO(newline="")
    np.savetxt(buf, rows, fmt="%.17g", delimiter=",", header=",".join(header), comments="")
    return buf.getvalue()


def write_csv(path: str | os.PathLike, header: list[str] | tuple[str, ...], rows: np.ndarray) -> Path:
    """Write :func:`csv_text` of ``header`` and ``rows`` to ``path``, atomically."""
    return atomic_write_text(path, csv_text(header, rows))
