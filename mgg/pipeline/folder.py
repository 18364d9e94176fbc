"""The output folder of a run: writable, locked against a second writer, cleaned of leftovers.

Every command that writes shards (``mgg run``, ``generate``, ``label``, ``transfer``) holds the
folder's lock (:class:`RunLock`) while it writes; leftover temporaries of a killed writer are
removed under the lock (:func:`remove_stale_temporaries`); an unwritable folder or a full disk
becomes one :class:`~mgg.errors.OutputError` (:func:`folder_error`).
"""

from __future__ import annotations

import errno
import logging
import os
import socket
from pathlib import Path

from mgg.errors import DiskFull, OutputError
from mgg.pipeline.executors import is_disk_full

log = logging.getLogger(__name__)

LOCK_FILE = ".mgg-run.lock"
LOG_FILE = "run.log"


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to a temporary file beside ``path`` and rename it into place."""
    tmp = path.parent / f".{path.name}.{os.getpid()}.tmp"
    try:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


#: what a damaged shard is renamed to, beside it: ``<object>.h5.corrupt`` (then ``.corrupt.1``,
#: ...); no lister reads it (they read ``*.h5``), and it is never deleted
CORRUPT_SUFFIX = ".corrupt"


def move_aside(path: Path, problem: str) -> Path:
    """Rename a damaged or incomplete shard beside itself so its task is redone; logs one
    warning naming both files and the ``problem``; returns the new path."""
    path = Path(path)
    for i in range(10_000):
        dest = path.with_name(path.name + CORRUPT_SUFFIX + (f".{i}" if i else ""))
        if not dest.exists():
            break
    os.rename(path, dest)
    log.warning("%s; moved it aside to %s and doing it again", problem, dest.name)
    return dest


def folder_error(out: Path, e: BaseException) -> OutputError:
    """The one-line error for a failed write into ``out``: :class:`DiskFull` or :class:`OutputError`."""
    if is_disk_full(e):
        return DiskFull(out)
    return OutputError(out, getattr(e, "strerror", None) or str(e))


def is_folder_error(e: OSError) -> bool:
    """True for write failures that are the folder's fault, not a task's (full, read-only, denied)."""
    return is_disk_full(e) or e.errno in (errno.EACCES, errno.EROFS, errno.EPERM)


def ensure_writable(out: Path) -> None:
    """Create ``out`` and write a probe file into it; :class:`OutputError` if that fails."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".mgg-write-test.{os.getpid()}.tmp"
        probe.write_text("ok")
        probe.unlink()
    except OSError as e:
        raise folder_error(out, e) from None


class RunLock:
    """An exclusive lock on the output folder, so two runs never write into it at once.

    ``flock`` is released by the kernel when its holder dies, so a SIGKILLed run never leaves a
    stale lock behind.
    """

    def __init__(self, out: Path) -> None:
        self.path = out / LOCK_FILE
        self.fh = None

    def __enter__(self) -> RunLock:
        from mgg.errors import RunLocked

        self.fh = open(self.path, "a+")
        try:
            import fcntl

            fcntl.flock(self.fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except ImportError:  # pragma: no cover - not POSIX: no lock
            pass
        except OSError:
            self.fh.seek(0)
            other = self.fh.read().strip() or "?"
            self.fh.close()
            raise RunLocked(self.path.parent, other) from None
        self.fh.seek(0)
        self.fh.truncate()
        self.fh.write(f"pid {os.getpid()} on {socket.gethostname()}\n")
        self.fh.flush()
        return self

    def __exit__(self, *exc) -> None:
        if self.fh is not None:
            self.fh.close()


def remove_stale_temporaries(out: Path) -> int:
    """Delete ``.*.tmp`` files left under ``out`` by writers that were killed; returns the count.

    Only called while holding the run lock, so no live writer of this run owns them.
    """
    n = 0
    for p in out.rglob(".*.tmp"):
        try:
            p.unlink()
            n += 1
        except FileNotFoundError:
            pass
    if n:
        log.info("removed %d temporary file(s) left by an interrupted run", n)
    return n


def attach_log_file(out: Path, level: int) -> logging.Handler:
    """Append mgg's log records at ``level`` and above to ``out/run.log``; returns the handler."""
    h = logging.FileHandler(out / LOG_FILE, encoding="utf-8")
    h.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    h.setLevel(level)
    logger = logging.getLogger("mgg")
    logger.addHandler(h)
    if logger.getEffectiveLevel() > level:
        logger.setLevel(level)
    return h
