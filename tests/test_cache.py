"""The compiled-code cache heals itself: a damaged library is rebuilt once with a one-line
warning, temporaries of interrupted builds are removed, an unwritable cache folder falls back to
a temporary one. Damage is done between two processes, as a user's disk would do it."""

from __future__ import annotations

import os
import signal
import socket
import stat
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from symse3 import _cache, codegen, se3

#: A child process: build se3.log's C in the cache, evaluate it, print the library's path.
CHILD = textwrap.dedent("""
    import warnings
    warnings.simplefilter("always")
    import numpy as np
    from symse3 import _cache, codegen, se3
    f = se3.log.function()
    lib = codegen.build([f], "cache_child")
    g = se3.exp([0.3, -0.2, 0.1, 1.0, 2.0, 3.0])
    xi = lib[f.name()](g).full().ravel()
    assert np.allclose(xi, [0.3, -0.2, 0.1, 1.0, 2.0, 3.0], rtol=0, atol=1e-14), xi
    print(lib.library)
""")


def _child(cache, env=None, code=CHILD) -> subprocess.CompletedProcess:
    environ = {**os.environ, "SYMSE3_CACHE": str(cache), **(env or {})}
    return subprocess.run([sys.executable, "-c", code], env=environ, capture_output=True,
                          text=True, timeout=300)


def _warnings(stderr: str) -> list[str]:
    return [ln for ln in stderr.splitlines() if "CacheWarning" in ln]


@pytest.fixture
def built(tmp_path) -> Path:
    """A cache with se3.log's library, built by another process; returns the library path."""
    first = _child(tmp_path)
    assert first.returncode == 0, first.stderr
    assert not _warnings(first.stderr), first.stderr
    return Path(first.stdout.strip())


def test_intact_cache_is_reused_without_a_warning(tmp_path, built):
    mtime = built.stat().st_mtime_ns
    again = _child(tmp_path)
    assert again.returncode == 0, again.stderr
    assert not _warnings(again.stderr) and built.stat().st_mtime_ns == mtime


def test_truncated_library_is_rebuilt_once_with_one_warning(tmp_path, built):
    data = built.read_bytes()
    built.write_bytes(data[: len(data) // 2])  # a full disk, a crash of another tool
    healed = _child(tmp_path)
    assert healed.returncode == 0, healed.stderr
    (line,) = _warnings(healed.stderr)
    assert "rebuilding" in line and "damaged" in line and "checksum" in line
    assert built.read_bytes() == data  # the same compiler gives the same library
    after = _child(tmp_path)
    assert after.returncode == 0 and not _warnings(after.stderr), after.stderr


def test_library_that_does_not_load_is_rebuilt(tmp_path, built):
    """An intact file that is not a loadable library for this machine (as one from another
    architecture or compiler): its checksum matches, loading it fails, it is rebuilt."""
    obj = built.with_name("object.o")  # a relocatable object: dlopen refuses it
    subprocess.run([codegen.find_compiler(), "-c", "-x", "c", "-", "-o", str(obj)],
                   input="int f(void) { return 1; }\n", text=True, check=True)
    os.replace(obj, built)
    built.with_name(built.name + ".sha256").write_text(_cache.digest(built))
    healed = _child(tmp_path)
    assert healed.returncode == 0, healed.stderr
    (line,) = _warnings(healed.stderr)
    assert "does not load" in line and "rebuilding" in line


def test_library_without_stamp_is_rebuilt(tmp_path, built):
    """A library of an older symse3 (no checksum stamp) is not trusted blindly."""
    built.with_name(built.name + ".sha256").unlink()
    healed = _child(tmp_path)
    assert healed.returncode == 0, healed.stderr
    (line,) = _warnings(healed.stderr)
    assert "no checksum stamp" in line


def test_temporaries_of_interrupted_builds_are_removed(tmp_path):
    """kill -9 in the middle of a compile leaves the compiler's output behind; the next build
    in that folder removes it (and leaves a live process's temporaries alone)."""
    slow_cc = tmp_path / "slow-cc"
    slow_cc.write_text(textwrap.dedent("""\
        #!/bin/sh
        out=""
        while [ $# -gt 0 ]; do [ "$1" = -o ] && out="$2"; shift; done
        case "$out" in *.tmp) echo partial > "$out"; sleep 120;; esac
        exit 1  # the -march=native probe: not supported
    """))
    slow_cc.chmod(slow_cc.stat().st_mode | stat.S_IEXEC)
    cache = tmp_path / "cache"
    child = subprocess.Popen([sys.executable, "-c", CHILD], start_new_session=True,
                             env={**os.environ, "SYMSE3_CACHE": str(cache), "CC": str(slow_cc)},
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while not list(cache.rglob("*.tmp")) and time.monotonic() < deadline:
        time.sleep(0.1)
    os.killpg(child.pid, signal.SIGKILL)
    child.wait()
    (left,) = list(cache.rglob("*.tmp"))  # the interrupted build's output
    host = socket.gethostname()
    live = left.with_name(f"other.so.{host}.{os.getpid()}.1{_cache.TMP}")
    live.write_text("a build in progress")
    old_remote = left.with_name(f"other.so.elsewhere.1.1{_cache.TMP}")
    old_remote.write_text("from a crashed node")
    os.utime(old_remote, (time.time() - 2 * _cache.STALE_SECONDS,) * 2)
    new_remote = left.with_name(f"new.so.elsewhere.1.1{_cache.TMP}")
    new_remote.write_text("maybe still compiling")
    healed = _child(cache)
    assert healed.returncode == 0, healed.stderr
    assert not left.exists() and not old_remote.exists()
    assert live.exists() and new_remote.exists()


def test_unwritable_cache_falls_back_to_a_temporary_folder(tmp_path):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("a file where the cache folder should be")
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    res = _child(blocker / "cache", env={"TMPDIR": str(tmp)})
    assert res.returncode == 0, res.stderr
    (line,) = _warnings(res.stderr)
    assert "cannot write the cache folder" in line and "SYMSE3_CACHE" in line
    assert Path(res.stdout.strip()).is_relative_to(tmp)


def test_symse3_cache_is_where_libraries_go(tmp_path, monkeypatch):
    monkeypatch.setenv("SYMSE3_CACHE", str(tmp_path / "mine"))
    assert codegen.cache_dir() == tmp_path / "mine"
    lib = codegen.build([se3.exp.function()], "cache_here")
    assert lib.library.is_relative_to(tmp_path / "mine")
