"""An exclusive lock on a results folder, so two processes never write the same results.

The lock is a file (e.g. ``DIR/study.lock``) holding the owner's pid, host, start time
and command, locked with ``flock``: the kernel releases it when the owner exits in any
way, ``kill -9`` included, so a stale lock never blocks. A lock file left behind by a
dead owner is recognised by its pid and reported when it is taken over. Where the file
system offers no ``flock``, the pid alone decides: a lock whose owner runs on this host
is respected, one whose pid is gone is stale.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import platform
import sys
import time
from pathlib import Path

NO_FLOCK = {errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOTSUP, errno.EINVAL}


class LockHeld(Exception):
    """Another live process holds the lock; the message names it."""


def pid_alive(pid: int) -> bool:
    """Whether a process with this pid exists on this host."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


def describe_holder(info: dict) -> str:
    """'pid 123 on host h, since <time>: <command>' for a lock file's contents."""
    cmd = " ".join(info.get("command") or [])
    return f"pid {info.get('pid')} on host {info.get('host')}, since {info.get('started_at')}" + (
        f": {cmd}" if cmd else ""
    )


class FolderLock:
    """Exclusive lock on a folder through the file ``folder/name``; ``acquire`` raises LockHeld when taken."""

    def __init__(self, folder: str | Path, name: str = "study.lock") -> None:
        self.path = Path(folder) / name
        self.fd: int | None = None
        self.stale: dict | None = None  # the dead owner's record when acquire took over a stale lock

    def _read(self) -> dict:
        try:
            doc = json.loads(self.path.read_text() or "{}")
            return doc if isinstance(doc, dict) else {}
        except (OSError, ValueError):
            return {}

    def acquire(self) -> FolderLock:
        """Take the lock or raise LockHeld naming its owner; a dead owner's lock is taken over (see ``stale``)."""
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                raise LockHeld(
                    f"{self.path.parent} is in use by another process ({describe_holder(self._read())})"
                ) from None
            except OSError as err:
                if err.errno not in NO_FLOCK:
                    os.close(fd)
                    raise
                info = self._read()  # no flock here: judge the recorded owner by its pid
                if (
                    info.get("host") == platform.node()
                    and info.get("pid") not in (None, os.getpid())
                    and pid_alive(int(info["pid"]))
                ):
                    os.close(fd)
                    raise LockHeld(
                        f"{self.path.parent} is in use by another process ({describe_holder(info)})"
                    ) from None
            try:  # the file may have been removed (released) between open and flock: then lock the new one
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        previous = self._read()
        self.stale = previous if previous.get("pid") is not None else None
        record = {
            "pid": os.getpid(),
            "host": platform.node(),
            "started_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "command": list(sys.orig_argv),
        }
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(record).encode(), 0)
        os.fsync(fd)
        self.fd = fd
        return self

    def release(self) -> None:
        """Remove the lock file and release the lock (no-op when not held)."""
        if self.fd is None:
            return
        try:
            self.path.unlink(missing_ok=True)
        finally:
            os.close(self.fd)
            self.fd = None

    def __enter__(self) -> FolderLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()
