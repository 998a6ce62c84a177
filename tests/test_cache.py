"""The compiled-code cache heals itself: a damaged library is rebuilt once with a one-line
warning, temporaries of interrupted builds are removed, an unwritable cache folder falls back to
a temporary one. Damage is done between two processes, as a user's disk would do it."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import stat
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from symse3 import codegen, se3
from symse3.codegen import _cache

#: A child process: build se3.log's C in the cache, evaluate it, print the library's path.
CHILD = textwrap.dedent("""
    import warnings
    warnings.simplefilter("always")
    import numpy as np
    from symse3 import codegen, se3
    from symse3.codegen import _cache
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


def _compiler(tmp_path, body: str) -> Path:
    """A compiler wrapper: ``body`` runs for the library compiles (output ``*.tmp``), then the
    real compiler; the -march=native probes go straight to the real one."""
    wrapper = tmp_path / "wrapped-cc"
    wrapper.write_text(textwrap.dedent(f"""\
        #!/bin/sh
        out=""
        for a in "$@"; do [ "$prev" = -o ] && out="$a"; prev="$a"; done
        case "$out" in *.tmp) {body};; esac
        exec {codegen.find_compiler()} "$@"
    """))
    wrapper.chmod(wrapper.stat().st_mode | stat.S_IEXEC)
    return wrapper


def _hold_lock(folder: Path) -> subprocess.Popen:
    """Another process (as in another PID namespace: its pid means nothing here) building in
    the cache entry ``folder``: it holds the entry's lock until killed."""
    folder.mkdir(parents=True, exist_ok=True)
    code = ("import fcntl, os, sys, time; fd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT); "
            "fcntl.flock(fd, fcntl.LOCK_EX); print('locked', flush=True); time.sleep(300)")
    holder = subprocess.Popen([sys.executable, "-c", code, str(folder / _cache.LOCK)],
                              stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "locked"
    return holder


def _partial_outputs(cache: Path) -> list[Path]:
    """The temporaries in which the fake compiler has written its partial output."""
    out = []
    for tmp in cache.rglob("*.tmp"):
        try:
            if tmp.read_text() == "partial\n":
                out.append(tmp)
        except OSError:         # renamed meanwhile
            pass
    return out


def test_temporaries_of_interrupted_builds_are_removed(tmp_path):
    """kill -9 in the middle of a compile leaves the compiler's output behind; the next build
    removes it. A build in progress elsewhere is left alone, whatever its temporaries are
    named: liveness is the entry's lock, not a pid (a process of another PID namespace on the
    same host has a pid that is dead here)."""
    slow_cc = _compiler(tmp_path, 'echo partial > "$out"; sleep 120; exit 1')
    cache = tmp_path / "cache"
    child = subprocess.Popen([sys.executable, "-c", CHILD], start_new_session=True,
                             env={**os.environ, "SYMSE3_CACHE": str(cache), "CC": str(slow_cc)},
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    # the compiler's output: the sources are staged under .tmp names too, but renamed at once
    while not _partial_outputs(cache) and time.monotonic() < deadline:
        time.sleep(0.1)
    os.killpg(child.pid, signal.SIGKILL)
    child.wait()
    (left,) = list(cache.rglob("*.tmp"))  # the interrupted build's output
    busy = cache / "other_library-0123456789abcdef"
    holder = _hold_lock(busy)
    dead_pid = max(int(p) for p in os.listdir("/proc") if p.isdigit()) + 1000
    live = busy / f"other.so.{socket.gethostname()}.{dead_pid}.1{_cache.TMP}"
    live.write_text("a build in progress in another PID namespace")
    try:
        healed = _child(cache)
        assert healed.returncode == 0, healed.stderr
        assert not left.exists() and live.exists()
    finally:
        holder.kill()
        holder.wait()
    again = _child(cache)  # that build died: its temporaries are stale now
    assert again.returncode == 0, again.stderr
    assert not live.exists()


def test_deleting_the_cache_while_the_compiler_runs(tmp_path):
    """The cache may be deleted at any time, even during a compile: the build starts again."""
    go = tmp_path / "go"
    waiting = tmp_path / "waiting"
    cc = _compiler(tmp_path, f'[ -e {go} ] || {{ touch {waiting}; while [ ! -e {go} ]; do '
                             'sleep 0.05; done; }')
    cache = tmp_path / "cache"
    child = subprocess.Popen([sys.executable, "-c", CHILD],
                             env={**os.environ, "SYMSE3_CACHE": str(cache), "CC": str(cc)},
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not waiting.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    shutil.rmtree(cache)
    go.touch()
    out, err = child.communicate(timeout=300)
    assert child.returncode == 0, err
    assert Path(out.strip()).is_file()


def test_one_compile_per_library_from_threads_and_processes(tmp_path):
    """4 threads in each of 2 processes make the same first call at once: one compile."""
    log = tmp_path / "compiles"
    cc = _compiler(tmp_path, f'echo "$out" >> {log}')
    code = textwrap.dedent("""
        import concurrent.futures as cf
        from symse3 import codegen, se3
        f = se3.log.function()
        with cf.ThreadPoolExecutor(4) as pool:
            libs = list(pool.map(lambda _: codegen.build([f], "cache_once").library, range(4)))
        assert len(set(libs)) == 1, libs
    """)
    env = {**os.environ, "SYMSE3_CACHE": str(tmp_path / "cache"), "CC": str(cc)}
    children = [subprocess.Popen([sys.executable, "-c", code], env=env, stderr=subprocess.PIPE,
                                 text=True) for _ in range(2)]
    for c in children:
        assert c.wait(timeout=300) == 0, c.stderr.read()
    assert len(log.read_text().splitlines()) == 1, log.read_text()


def test_a_stamp_damaged_in_its_text_is_healed(tmp_path, built):
    sha = built.with_name(built.name + ".sha256")
    text = bytearray(sha.read_bytes())
    text[3] ^= 0xFF  # no longer ASCII
    sha.write_bytes(bytes(text))
    healed = _child(tmp_path)
    assert healed.returncode == 0, healed.stderr
    (line,) = _warnings(healed.stderr)
    assert "stamp is damaged" in line
    after = _child(tmp_path)
    assert after.returncode == 0 and not _warnings(after.stderr), after.stderr


@pytest.mark.parametrize("which", ["stamp", "library", "source"])
def test_a_folder_where_a_cache_file_should_be(tmp_path, built, which):
    path = {"stamp": built.with_name(built.name + ".sha256"), "library": built,
            "source": built.with_name("cache_child.c")}[which]
    path.unlink()
    (path / "inside").mkdir(parents=True)
    healed = _child(tmp_path)
    assert healed.returncode == 0, healed.stderr
    assert len(_warnings(healed.stderr)) == 1, healed.stderr
    assert path.is_file()
    after = _child(tmp_path)
    assert after.returncode == 0 and not _warnings(after.stderr), after.stderr


def test_a_damaged_fastcall_extension_is_rebuilt_with_a_warning(tmp_path):
    code = "from symse3.codegen import cfunction; print(cfunction.fastcall_module() is not None)"
    first = _child(tmp_path, code=code)
    assert first.returncode == 0 and first.stdout.strip() == "True", first.stderr
    (library,) = [p for p in tmp_path.glob("fastcall-*/_fastcall*") if p.suffix == ".so"]
    library.write_bytes(library.read_bytes()[:1000])
    healed = _child(tmp_path, code=code)
    assert healed.returncode == 0 and healed.stdout.strip() == "True", healed.stderr
    (line,) = _warnings(healed.stderr)
    assert "rebuilding the cached extension" in line


def test_a_group_writable_cache_folder_is_not_used(tmp_path):
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    res = _child(shared, env={"TMPDIR": str(tmp)})
    assert res.returncode == 0, res.stderr
    (line,) = _warnings(res.stderr)
    assert "may be written by other accounts" in line
    assert not Path(res.stdout.strip()).is_relative_to(shared)


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() != 0,
                    reason="making a folder of another account needs root")
def test_a_cache_folder_of_another_account_is_never_loaded_from(tmp_path):
    """A library planted in the fallback folder by another account (uid 65534) is not loaded,
    nor one in a configured folder that account owns: a private folder is used instead."""
    planted = tmp_path / "planted"
    assert _child(planted).returncode == 0  # a real library, then handed to the other account
    tmp = tmp_path / "tmp"
    tmp.mkdir(mode=0o1777)
    fallback = tmp / f"symse3-cache-{os.getuid()}"
    shutil.copytree(planted, fallback)
    for folder in (planted, fallback):
        for p in [folder, *folder.rglob("*")]:
            os.chown(p, 65534, 65534)
    unwritable = tmp_path / "a-file"
    unwritable.write_text("not a folder")
    for configured in (unwritable / "cache", planted):
        res = _child(configured, env={"TMPDIR": str(tmp)})
        assert res.returncode == 0, res.stderr
        (line,) = _warnings(res.stderr)
        assert "belongs to another account (uid 65534)" in line and "private folder" in line
        used = Path(res.stdout.strip())
        assert not used.is_relative_to(planted) and not used.is_relative_to(fallback)
        assert _cache.untrusted(used.parent.parent) is None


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
