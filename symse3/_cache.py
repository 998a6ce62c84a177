"""The compiled-code cache: where libraries live, and how it heals itself.

Every file is written under a temporary name unique to the host, process and thread
(``<file>.<host>.<pid>.<thread>.tmp``) and renamed into place, so a reader sees the old or the
new content, never a part. A library is stamped with its SHA-256 (``<library>.sha256``, written
before the library), and :func:`damage` compares the two before it is loaded. Temporaries of
interrupted builds are removed by later builds (:func:`remove_stale_temporaries`). A cache folder
that cannot be created or written falls back to a per-user folder in the system's temporary
directory. docs/concurrency.md has the whole story.
"""

from __future__ import annotations

import functools
import hashlib
import os
import socket
import tempfile
import threading
import time
import warnings
from pathlib import Path

__all__ = ["CacheWarning", "cache_dir", "staging", "write_atomic", "remove_stale_temporaries",
           "digest", "stamp", "damage", "TMP", "STALE_SECONDS"]


class CacheWarning(UserWarning):
    """The compiled-code cache needed repair: a damaged library rebuilt, or a fallback folder."""


#: Suffix of the temporary files of a build (``<name>.<host>.<pid>.<thread>.tmp``).
TMP = ".tmp"
#: Temporary files of another host (whose processes we cannot see) older than this are stale.
STALE_SECONDS = 24 * 3600


def _configured_cache() -> Path:
    return Path(os.environ.get("SYMSE3_CACHE") or Path.home() / ".cache" / "symse3")


@functools.cache
def _usable_cache(configured: Path) -> Path:
    """``configured`` if it can be created and written, else a per-user temporary folder."""
    for candidate in (configured, Path(tempfile.gettempdir()) / f"symse3-cache-{_user()}"):
        try:
            candidate.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryFile(dir=candidate) as probe:
                probe.write(b"symse3")              # a folder we may list but not write fails
        except OSError as err:
            reason = err
            continue
        if candidate != configured:
            warnings.warn(f"symse3: cannot write the cache folder {configured} ({reason}); "
                          f"using {candidate} (set SYMSE3_CACHE to choose another)",
                          CacheWarning, stacklevel=3)
        return candidate
    raise OSError(f"symse3: no writable cache folder: {configured} ({reason}); set SYMSE3_CACHE")


def _user() -> str:
    try:
        return str(os.getuid())
    except AttributeError:  # Windows
        return os.environ.get("USERNAME", "user")


def cache_dir() -> Path:
    """Where compiled libraries are kept: ``$SYMSE3_CACHE`` or ``~/.cache/symse3``; if that folder
    cannot be created or written (a read-only home on a cluster node), a per-user folder in the
    system's temporary directory, with a :class:`CacheWarning`."""
    return _usable_cache(_configured_cache())



def staging(path: Path) -> Path:
    """A temporary name beside ``path``, unique to this host, process and thread."""
    owner = f"{socket.gethostname()}.{os.getpid()}.{threading.get_ident()}"
    return path.with_name(f"{path.name}.{owner}{TMP}")


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename: a reader sees the old
    or the new content, never a part."""
    staged = staging(path)
    try:
        staged.write_bytes(data)
        os.replace(staged, path)
    finally:
        staged.unlink(missing_ok=True)


def remove_stale_temporaries(pattern: str, folder: Path) -> None:
    """Remove the temporary files of interrupted builds (``folder.glob(pattern)``): this
    host's whose process is gone, and any older than a day (another host's)."""
    host = socket.gethostname()
    for tmp in folder.glob(pattern):
        parts = tmp.name[: -len(TMP)].rsplit(".", 3)
        if len(parts) != 4:
            continue
        try:
            if parts[1] == host:
                stale = not _alive(int(parts[2]))
            else:
                stale = time.time() - tmp.stat().st_mtime > STALE_SECONDS
            if stale:
                tmp.unlink()
        except (OSError, ValueError):
            continue  # removed by someone else, or not one of ours


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # exists, another user's
    return True


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def stamp(library: Path) -> Path:
    return library.with_name(library.name + ".sha256")



def damage(library: Path) -> str | None:
    """Why the cached ``library`` cannot be trusted (no stamp, or a stamp that does not match
    its content), or None if it is intact."""
    try:
        expected = stamp(library).read_text().strip()
    except OSError:
        return "it has no checksum stamp (built by an older symse3?)"
    return None if digest(library) == expected else "damaged: its checksum does not match"
