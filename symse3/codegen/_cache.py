"""The compiled-code cache: where libraries live, who may write there, and how it heals itself.

**Trust.** Libraries are loaded (and so run) from a folder only if it belongs to this user and
no one else may write to it: a cache folder that another account created, or that is group or
world writable, is not used; a fresh private folder (``tempfile.mkdtemp``) takes its place,
with a :class:`CacheWarning`.

**Entries and locks.** Each library lives in its own entry folder. Whoever builds or checks an
entry holds an exclusive lock on its ``.lock`` file (``flock``: between the threads of a process
as between processes, across PID namespaces and containers sharing the disk), so a library is
compiled once however many threads and processes ask for it at the same moment. Files are
written under a random temporary name (``<file>.<token>.tmp``) and renamed into place, so a
reader sees the old or the new content, never a part. The holder of an entry's lock removes the
temporaries it finds there: nobody else can be writing them. Liveness is the lock, never a pid.

**Healing.** A library is stamped with its SHA-256 (``<library>.sha256``, written before the
library), and :func:`damage` compares the two before it is loaded; any unreadable, undecodable
or misplaced file (a folder where a file should be) counts as damage and is rebuilt with a
:class:`CacheWarning`. docs/concurrency.md has the whole story.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import secrets
import shutil
import stat
import tempfile
import threading
import warnings
from pathlib import Path

try:
    import fcntl
except ImportError:  # Windows: locks between the threads of a process only
    fcntl = None

__all__ = ["CacheWarning", "cache_dir", "untrusted", "entry", "sweep", "staging",
           "write_atomic", "replace", "digest", "stamp", "damage", "TMP", "LOCK"]


class CacheWarning(UserWarning):
    """The compiled-code cache needed repair: a damaged file rebuilt, or another folder used."""


#: Suffix of the temporary files of a build (``<name>.<token>.tmp``).
TMP = ".tmp"
#: The lock file of a cache entry.
LOCK = ".lock"


def _configured_cache() -> Path:
    return Path(os.environ.get("SYMSE3_CACHE") or Path.home() / ".cache" / "symse3")


def untrusted(folder: Path) -> str | None:
    """Why code must not be loaded from ``folder`` (another owner, writable by others, not a
    folder), or None if it is this user's own.

    Examples
    --------
    >>> import tempfile
    >>> untrusted(Path(tempfile.mkdtemp())) is None
    True
    """
    try:
        info = folder.stat()
    except OSError as err:
        return f"cannot be read ({err.strerror or err})"
    if not stat.S_ISDIR(info.st_mode):
        return "is not a folder"
    if hasattr(os, "getuid") and info.st_uid != os.getuid():
        return f"belongs to another account (uid {info.st_uid})"
    if info.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return f"may be written by other accounts (mode {stat.filemode(info.st_mode)})"
    return None


@functools.cache
def _usable_cache(configured: Path) -> Path:
    """``configured`` if it can be created, is this user's own and can be written; else the
    per-user folder in the temporary directory under the same conditions; else a fresh private
    folder."""
    fallback = Path(tempfile.gettempdir()) / f"symse3-cache-{_user()}"
    reasons = []
    for candidate in (configured, fallback):
        try:
            candidate.mkdir(mode=0o700, parents=True, exist_ok=True)
            why = untrusted(candidate)
            if why is not None:
                reasons.append(f"will not load code from the cache folder {candidate}: it {why}")
                continue
            with tempfile.TemporaryFile(dir=candidate) as probe:
                probe.write(b"symse3")  # a folder we may list but not write fails here
        except OSError as err:
            reasons.append(f"cannot write the cache folder {candidate} ({err.strerror or err})")
            continue
        if reasons:
            _warn(f"{'; '.join(reasons)}; using {candidate} (set SYMSE3_CACHE to choose "
                  "another)")
        return candidate
    private = Path(tempfile.mkdtemp(prefix="symse3-cache-"))
    _warn(f"{'; '.join(reasons)}; using the private folder {private} for this process "
          "(compiled code is not kept; set SYMSE3_CACHE to a folder of your own)")
    return private


def _warn(message: str) -> None:
    warnings.warn(f"symse3: {message}", CacheWarning, stacklevel=4)


def _user() -> str:
    try:
        return str(os.getuid())
    except AttributeError:  # Windows
        return os.environ.get("USERNAME", "user")


def cache_dir() -> Path:
    """Where compiled libraries are kept: ``$SYMSE3_CACHE`` or ``~/.cache/symse3``; if that folder
    cannot be created or written, or is not this user's own (:func:`untrusted`), a per-user
    folder in the system's temporary directory (under the same conditions), else a fresh
    private folder; with a :class:`CacheWarning` whenever the configured folder is not used."""
    return _usable_cache(_configured_cache())


_THREAD_LOCKS: dict[str, threading.Lock] = {}
_THREAD_LOCKS_GUARD = threading.Lock()


def _thread_lock(folder: Path) -> threading.Lock:
    with _THREAD_LOCKS_GUARD:
        return _THREAD_LOCKS.setdefault(str(folder.resolve()), threading.Lock())


@contextlib.contextmanager
def entry(folder: Path, blocking: bool = True):
    """Hold the lock of the cache entry ``folder`` (created if missing): one holder at a time,
    among threads and processes. The holder's first act is to remove the temporaries of
    interrupted builds there. ``blocking=False``: yields None, holding nothing, when another
    holds it."""
    lock = _thread_lock(folder)  # flock alone serialises threads too on Linux, not everywhere
    if not lock.acquire(blocking):
        yield None
        return
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with _flocked(folder, blocking) as free:
            if free:
                _remove_temporaries(folder)
            yield folder if free else None
    finally:
        lock.release()


@contextlib.contextmanager
def _flocked(folder: Path, blocking: bool):
    """The entry's lock file, locked (``blocking=False``: yields False when another holds it)."""
    if fcntl is None:
        yield True
        return
    lock = folder / LOCK
    clear_way(lock, keep_file=True)
    fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o600)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if blocking else fcntl.LOCK_NB))
        except BlockingIOError:
            yield False
            return
        yield True
    finally:
        os.close(fd)  # releases the lock


def _remove_temporaries(folder: Path) -> None:
    for tmp in folder.glob(f"*{TMP}"):
        with contextlib.suppress(OSError):
            clear_way(tmp)


def sweep(root: Path) -> None:
    """Remove the temporaries of interrupted builds in every entry of the cache ``root`` whose
    lock nobody holds (an entry being built is left alone)."""
    for folder in {tmp.parent for tmp in root.glob(f"*/*{TMP}")}:
        lock = _thread_lock(folder)
        if not lock.acquire(blocking=False):  # a thread of ours is building there
            continue
        try:
            with contextlib.suppress(OSError), _flocked(folder, blocking=False) as free:
                if free:
                    _remove_temporaries(folder)
        finally:
            lock.release()


def staging(path: Path) -> Path:
    """A fresh temporary name beside ``path`` (random: no two writers share one)."""
    return path.with_name(f"{path.name}.{secrets.token_hex(8)}{TMP}")


def clear_way(path: Path, keep_file: bool = False) -> None:
    """Remove what stands at ``path``: a folder (or a link) where a file should be, and the
    file itself unless ``keep_file``."""
    if path.is_symlink() or (path.exists() and not path.is_dir() and not keep_file):
        path.unlink(missing_ok=True)
    elif path.is_dir():
        shutil.rmtree(path, ignore_errors=True)


def replace(staged: Path, path: Path) -> None:
    """Move the finished ``staged`` file to ``path``, whatever stood there."""
    if path.is_dir() and not path.is_symlink():
        clear_way(path)
    os.replace(staged, path)


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename: a reader sees the old
    or the new content, never a part."""
    staged = staging(path)
    try:
        staged.write_bytes(data)
        replace(staged, path)
    finally:
        staged.unlink(missing_ok=True)


def read(path: Path) -> bytes | None:
    """The content of the file at ``path``, or None if there is no readable file there."""
    try:
        return path.read_bytes()
    except OSError:
        return None


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def stamp(library: Path) -> Path:
    return library.with_name(library.name + ".sha256")


def damage(library: Path) -> str | None:
    """Why the cached ``library`` cannot be trusted (not a readable file, no stamp, a stamp
    that cannot be read or does not match its content), or None if it is intact."""
    try:
        actual = digest(library)
    except OSError as err:
        return f"it cannot be read ({err.strerror or err})"
    try:
        expected = stamp(library).read_text(encoding="ascii").strip()
    except FileNotFoundError:
        return "it has no checksum stamp (built by an older symse3?)"
    except (OSError, UnicodeDecodeError):
        return "its checksum stamp is damaged"
    return None if actual == expected else "damaged: its checksum does not match"
