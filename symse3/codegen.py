"""Generate C from CasADi Functions, compile it, and load it back.

``build([f, g], "name")`` writes ``name.c`` and ``name.h`` with CasADi's CodeGenerator, compiles
them with the system C compiler (``-O3 -fPIC -shared``, plus ``-march=native`` where the compiler
has it: the library is loaded on the machine that built it, and FMA/AVX make the SE(3) maps
10-25 % faster) and loads the library with ``casadi.external``. Libraries are cached by a hash of
the generated source, the compiler command and the CPU that ``-march=native`` resolved to, so an
unchanged function is never recompiled and a cache shared between machines never hands one a
library built for another; the compiled file is moved into place atomically, which makes
concurrent builds of the same source safe (from threads and from processes).

The cache heals itself: each library has a SHA-256 stamp written after it was compiled; a library
whose stamp does not match (truncated, overwritten) or that fails to load (another architecture,
another compiler's runtime) is rebuilt once, with a one-line :class:`CacheWarning`. Temporary
files of an interrupted build are removed by the next build in that folder. A cache folder that
cannot be created or written falls back to a per-user folder in the system's temporary directory,
with a warning.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from symse3._threads import PerThread

__all__ = ["build", "generate", "CompiledLibrary", "CFunction", "CompilerNotFound",
           "CompileError", "LoadError", "CacheWarning", "cache_dir", "find_compiler",
           "compile_flags", "native_target"]

CFLAGS = ["-O3", "-fPIC", "-shared"]
NATIVE = "-march=native"


class CompilerNotFound(RuntimeError):
    """No C compiler on this machine."""


class CompileError(RuntimeError):
    """The C compiler rejected the generated code; the message carries its output."""


class LoadError(RuntimeError):
    """A freshly compiled library could not be loaded (after the one rebuild of a bad cache)."""


class CacheWarning(UserWarning):
    """The compiled-code cache needed repair: a damaged library rebuilt, or a fallback folder."""


#: Suffix of the temporary files of a build (``<name>.<host>.<pid>.<thread>.tmp``).
_TMP = ".tmp"
#: Temporary files of another host (whose processes we cannot see) older than this are stale.
_STALE_SECONDS = 24 * 3600


def _configured_cache() -> Path:
    return Path(os.environ.get("SYMSE3_CACHE") or Path.home() / ".cache" / "symse3")


@functools.cache
def _usable_cache(configured: Path) -> Path:
    """``configured`` if it can be created and written, else a per-user temporary folder."""
    for candidate in (configured, Path(tempfile.gettempdir()) / f"symse3-cache-{_user()}"):
        try:
            candidate.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryFile(dir=candidate):
                pass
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


def find_compiler() -> str:
    """The C compiler to use: ``$CC`` if set, else the first of cc, gcc, clang on PATH."""
    candidates = [os.environ["CC"]] if os.environ.get("CC") else ["cc", "gcc", "clang"]
    for cc in candidates:
        path = shutil.which(cc)
        if path:
            return path
    raise CompilerNotFound(
        "no C compiler found (looked for " + ", ".join(candidates) + "). Install one, e.g. "
        "'apt-get install gcc' on Debian/Ubuntu, 'xcode-select --install' on macOS, or set CC."
    )


@functools.cache
def native_target(cc: str) -> str:
    """What ``cc -march=native`` resolves to on this machine (the compiler's own expansion of the
    flag, e.g. ``-march=rocketlake -mavx2 -mfma ...``), or ``""`` if ``cc`` does not accept it
    or cannot compile (and assemble) a small function with it."""
    probe = subprocess.run([cc, NATIVE, "-O2", "-c", "-x", "c", "-", "-o", os.devnull],
                           input="double f(double x, double y) { return x * y + 1.0; }\n",
                           capture_output=True, text=True)
    if probe.returncode != 0:
        return ""
    proc = subprocess.run([cc, NATIVE, "-###", "-E", "-x", "c", os.devnull],
                          capture_output=True, text=True)
    return proc.stderr if proc.returncode == 0 else ""


def compile_flags(cc: str, native: bool = True) -> list[str]:
    """The flags :func:`build` compiles with: :data:`CFLAGS`, and ``-march=native`` if asked for
    and ``cc`` has it."""
    return [*CFLAGS, NATIVE] if native and native_target(cc) else list(CFLAGS)


@dataclass
class CompiledLibrary:
    """Loaded generated code: ``lib["f"]`` (or ``lib.f``) is the compiled ``casadi.Function``."""

    name: str
    c_file: Path
    header: Path
    library: Path
    functions: dict[str, ca.Function] = field(default_factory=dict)

    def __getitem__(self, key: str) -> ca.Function:
        return self.functions[key]

    def __getattr__(self, key: str) -> ca.Function:
        try:
            return self.functions[key]
        except KeyError:
            raise AttributeError(key) from None

    def __contains__(self, key: str) -> bool:
        return key in self.functions

    def __iter__(self):
        return iter(self.functions)


def generate(functions, name: str, directory) -> tuple[Path, Path]:
    """Write ``<name>.c`` and ``<name>.h`` for the functions into ``directory`` (no compiler
    needed); returns their paths. :func:`build` compiles what this writes."""
    if isinstance(functions, ca.Function):
        functions = [functions]
    directory = Path(directory)
    gen = ca.CodeGenerator(name + ".c", {"with_header": True, "with_mem": False})
    for f in functions:
        gen.add(f)
    directory.mkdir(parents=True, exist_ok=True)
    gen.generate(str(directory) + os.sep)  # the argument is a prefix: the folder, with a slash
    return directory / (name + ".c"), directory / (name + ".h")


def _staging(path: Path) -> Path:
    """A temporary name beside ``path``, unique to this host, process and thread."""
    owner = f"{socket.gethostname()}.{os.getpid()}.{threading.get_ident()}"
    return path.with_name(f"{path.name}.{owner}{_TMP}")


def _write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename: a reader sees the old
    or the new content, never a part."""
    staged = _staging(path)
    try:
        staged.write_bytes(data)
        os.replace(staged, path)
    finally:
        staged.unlink(missing_ok=True)


def _remove_stale_temporaries(pattern: str, folder: Path) -> None:
    """Remove the temporary files of interrupted builds (``folder.glob(pattern)``): this
    host's whose process is gone, and any older than a day (another host's)."""
    host = socket.gethostname()
    for tmp in folder.glob(pattern):
        parts = tmp.name[: -len(_TMP)].rsplit(".", 3)
        if len(parts) != 4:
            continue
        try:
            if parts[1] == host:
                stale = not _alive(int(parts[2]))
            else:
                stale = time.time() - tmp.stat().st_mtime > _STALE_SECONDS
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


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _stamp(library: Path) -> Path:
    return library.with_name(library.name + ".sha256")


def _compile(cc: str, flags: list[str], c_file: Path, library: Path) -> None:
    """Compile ``c_file`` into ``library`` and stamp it with its SHA-256, both moved into place
    atomically (the stamp first: a reader never sees a new library with an old stamp)."""
    staged = _staging(library)
    cmd = [cc, *flags, str(c_file), "-o", str(staged), "-lm"]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise CompileError(f"{' '.join(cmd)} failed:\n{proc.stderr.strip()}")
        _write_atomic(_stamp(library), _digest(staged).encode())
        os.replace(staged, library)
    finally:
        staged.unlink(missing_ok=True)


def _damage(library: Path) -> str | None:
    """Why the cached ``library`` cannot be trusted (no stamp, or a stamp that does not match
    its content), or None if it is intact."""
    stamp = _stamp(library)
    try:
        expected = stamp.read_text().strip()
    except OSError:
        return "it has no checksum stamp (built by an older symse3?)"
    return None if _digest(library) == expected else "damaged: its checksum does not match"


def _load(functions, library: Path) -> dict[str, ca.Function]:
    return {f.name(): ca.external(f.name(), str(library)) for f in functions}


def _first_line(err: Exception) -> str:
    lines = [ln.strip() for ln in str(err).splitlines() if ln.strip()]
    return next((ln for ln in reversed(lines) if "cannot open" in ln or "error" in ln.lower()),
                lines[-1] if lines else type(err).__name__)


def build(functions, name: str, directory=None, native: bool = True) -> CompiledLibrary:
    """Generate, compile and load C code for one or more ``casadi.Function`` objects.

    Parameters
    ----------
    functions : casadi.Function or list of them
    name : str
        Base name of the C file, header and library (a C identifier prefix).
    directory : path, optional
        Where ``<name>.c``, ``<name>.h`` and the library are written. By default a folder of the
        cache named after the content hash.
    native : bool
        Compile for this machine's CPU (``-march=native``, if the compiler has it). Pass False
        for a library that is to run on other machines of the same architecture.

    Returns
    -------
    CompiledLibrary
        Maps each function's name to the loaded compiled function; exposes ``c_file``,
        ``header`` and ``library``.

    Raises
    ------
    CompilerNotFound, CompileError
        No C compiler; the compiler rejected the code.
    LoadError
        The library does not load even when freshly compiled.

    Warns
    -----
    CacheWarning
        A cached library was damaged and is rebuilt, or the cache folder is not writable.
    """
    if isinstance(functions, ca.Function):
        functions = [functions]
    functions = list(functions)
    if not functions or not all(isinstance(f, ca.Function) for f in functions):
        raise ValueError("build: expected a casadi.Function or a non-empty list of them")
    if not name.isidentifier():
        raise ValueError(f"build: name must be a C identifier, got {name!r}")
    cc = find_compiler()
    flags = compile_flags(cc, native)
    target = native_target(cc) if NATIVE in flags else ""

    with tempfile.TemporaryDirectory() as tmp:
        c_tmp, h_tmp = generate(functions, name, Path(tmp))
        source = c_tmp.read_bytes() + h_tmp.read_bytes()
        key = source + " ".join([cc, *flags, target]).encode()
        digest = hashlib.sha256(key).hexdigest()[:16]
        root = None if directory is not None else cache_dir()
        out = Path(directory) if root is None else root / f"{name}-{digest}"
        out.mkdir(parents=True, exist_ok=True)
        c_file, header = out / c_tmp.name, out / h_tmp.name
        library = out / f"{name}-{digest}{'.dll' if sys.platform == 'win32' else '.so'}"
        if root is None:
            _remove_stale_temporaries(f"*{_TMP}", out)
        else:  # an interrupted build of any library of the cache (its key may differ from ours)
            _remove_stale_temporaries(f"*/*{_TMP}", root)
        for src, dst in ((c_tmp, c_file), (h_tmp, header)):
            if not dst.exists() or dst.read_bytes() != src.read_bytes():
                _write_atomic(dst, src.read_bytes())
    return CompiledLibrary(name, c_file, header, library,
                           _load_healed(functions, cc, flags, c_file, library))


def _load_healed(functions, cc: str, flags: list[str], c_file: Path, library: Path) -> dict:
    """Load the functions from ``library``, compiling it first if it is missing; a cached
    library that is damaged or does not load is rebuilt once, with a :class:`CacheWarning`."""
    fresh = not library.exists()
    if fresh:
        _compile(cc, flags, c_file, library)
    reason = None if fresh else _damage(library)
    if reason is None:
        try:
            return _load(functions, library)
        except RuntimeError as err:
            if fresh:
                raise LoadError(f"{library} was just compiled but does not load: "
                                f"{_first_line(err)}") from err
            reason = f"it does not load ({_first_line(err)})"
    warnings.warn(f"symse3: rebuilding the cached library {library}: {reason}", CacheWarning,
                  stacklevel=3)
    _compile(cc, flags, c_file, library)
    try:
        return _load(functions, library)
    except RuntimeError as err:
        raise LoadError(f"{library} was rebuilt but does not load: {_first_line(err)}") from err


class CFunction:
    """A compiled ``casadi.Function`` of a :func:`build` library, called through ctypes with
    numpy buffers: ``f(*inputs) -> [outputs]`` (dense, float64, column-major).

    ``casadi.external`` converts every input and output to ``casadi.DM`` (for the tables of a
    long simulation that costs more than the simulation itself); here the numpy arrays are handed
    to the generated C directly. Inputs and outputs must be dense. Safe to call from several
    threads at once: each thread gets its own work arrays (the generated code keeps no other
    state).
    """

    def __init__(self, library, function: ca.Function):
        self.function = function
        name = function.name()
        for sp in [function.sparsity_in(i) for i in range(function.n_in())] + \
                [function.sparsity_out(i) for i in range(function.n_out())]:
            if not sp.is_dense():
                raise ValueError(f"{name}: CFunction needs dense inputs and outputs")
        self._dll = ctypes.CDLL(str(library))
        int_size = getattr(self._dll, f"{name}_casadi_int_size", None)
        if int_size is not None and int_size() != ctypes.sizeof(ctypes.c_longlong):
            raise RuntimeError(f"{name}: unexpected casadi_int size {int_size()}")
        sizes = [ctypes.c_longlong() for _ in range(4)]
        getattr(self._dll, f"{name}_work")(*[ctypes.byref(v) for v in sizes])
        self._sizes = [max(v.value, 1) for v in sizes]
        self._entry = getattr(self._dll, name)
        self._entry.restype = ctypes.c_int
        self._work = PerThread(self._allocate)
        # shapes once: a call of a planner's step is tens of microseconds of C
        self._in = [(function.size_in(i), function.numel_in(i)) for i in range(function.n_in())]
        self._out = [function.size_out(i) for i in range(function.n_out())]

    def _allocate(self):
        """This thread's pointer arrays and integer and real work arrays."""
        n_arg, n_res, n_iw, n_w = self._sizes
        iw, w = np.zeros(n_iw, dtype=np.int64), np.zeros(n_w)
        return ((ctypes.c_void_p * n_arg)(), (ctypes.c_void_p * n_res)(), iw, w,
                iw.ctypes.data_as(ctypes.c_void_p), w.ctypes.data_as(ctypes.c_void_p))

    def __call__(self, *args) -> list[np.ndarray]:
        f = self.function
        if len(args) != len(self._in):
            raise TypeError(f"{f.name()}: expected {f.n_in()} inputs, got {len(args)}")
        arg, res, _, _, iw, w = self._work.get()
        ins = []
        for i, (a, (shape, numel)) in enumerate(zip(args, self._in, strict=True)):
            x = np.asarray(a, dtype=np.float64)
            if x.size != numel:
                raise ValueError(f"{f.name()}: input {f.name_in(i)} needs {numel} "
                                 f"numbers {shape}, got shape {x.shape}")
            if x.shape != shape:
                x = x.reshape(shape, order="F")
            ins.append(np.asfortranarray(x))  # no copy when it is column-major already
            arg[i] = ins[-1].ctypes.data
        outs = [np.zeros(shape, order="F") for shape in self._out]
        for i, o in enumerate(outs):
            res[i] = o.ctypes.data
        status = self._entry(arg, res, iw, w, 0)
        if status != 0:
            raise RuntimeError(f"{f.name()}: the generated code returned {status}")
        return outs


_HARNESS = r"""
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "%(header)s"

static double now(void) {
  struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec;
}
/* CasADi's compact sparsity: {nrow, ncol, 1} is dense, else {nrow, ncol, colind..., row...} */
static casadi_int nnz(const casadi_int* sp) { return sp[2] == 1 ? sp[0] * sp[1] : sp[2 + sp[1]]; }
static int cmp(const void* a, const void* b) {
  double x = *(const double*)a, y = *(const double*)b; return (x > y) - (x < y);
}
int main(int argc, char** argv) {
  long inner = atol(argv[2]), repeats = atol(argv[3]);
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  %(f)s_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  const casadi_real** arg = malloc(sizeof(casadi_real*) * sz_arg);
  casadi_real** res = malloc(sizeof(casadi_real*) * sz_res);
  casadi_int* iw = malloc(sizeof(casadi_int) * (sz_iw + 1));
  casadi_real* w = malloc(sizeof(casadi_real) * (sz_w + 1));
  FILE* fp = fopen(argv[1], "rb");
  for (casadi_int i = 0; i < %(f)s_n_in(); ++i) {
    casadi_int n = nnz(%(f)s_sparsity_in(i));
    casadi_real* x = malloc(sizeof(casadi_real) * (n + 1));
    if (fread(x, sizeof(casadi_real), n, fp) != (size_t)n) return 2;
    arg[i] = x;
  }
  fclose(fp);
  for (casadi_int i = 0; i < %(f)s_n_out(); ++i) {
    casadi_int n = nnz(%(f)s_sparsity_out(i));
    res[i] = malloc(sizeof(casadi_real) * (n + 1));
  }
  double* times = malloc(sizeof(double) * repeats);
  volatile double sink = 0;
  /* warm up (page faults of fresh buffers, CPU clock ramp) before anything is timed */
  for (double t_end = now() + atof(argv[4]); now() < t_end;) {
    %(f)s(arg, res, iw, w, 0); sink += res[0][0];
  }
  for (long r = 0; r < repeats; ++r) {
    double t0 = now();
    for (long k = 0; k < inner; ++k) { %(f)s(arg, res, iw, w, 0); sink += res[0][0]; }
    times[r] = (now() - t0) / inner;
  }
  qsort(times, repeats, sizeof(double), cmp);
  printf("%%.9e\n", times[repeats / 2]);
  return 0;
}
"""


def time_c(function: ca.Function, inputs, inner: int = 1, repeats: int = 21,
           warmup: float = 0.2) -> float:
    """Median wall time in seconds of one call of ``function``'s generated C, timed in C.

    A small C program (no Python in the loop) is generated next to the function's code, fed
    ``inputs`` (one array per input, dense column-major), and run; it calls the function for
    ``warmup`` seconds untimed (the first passes over fresh buffers pay page faults and a slow
    CPU clock: up to 2x on a VM), then ``inner`` times per sample, and reports the median over
    ``repeats`` samples. Used by the benchmarks in ``bench/`` to report the cost of generated
    code as a user's C loop sees it in steady state.
    """
    lib = build([function], function.name())
    harness = lib.c_file.with_name(f"time_{function.name()}.c")
    exe = lib.c_file.with_name(f"time_{function.name()}")
    text = _HARNESS % {"header": lib.header.name, "f": function.name()}
    if not harness.exists() or harness.read_text() != text:
        _write_atomic(harness, text.encode())
    if not exe.exists() or exe.stat().st_mtime < harness.stat().st_mtime:
        staged = _staging(exe)
        cc = find_compiler()
        flags = [f for f in compile_flags(cc) if f not in ("-fPIC", "-shared")]
        cmd = [cc, *flags, str(harness), str(lib.c_file), "-o", str(staged), "-lm"]
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True)
            if proc.returncode != 0:
                raise CompileError(f"{' '.join(cmd)} failed:\n{proc.stderr.strip()}")
            os.replace(staged, exe)
        finally:
            staged.unlink(missing_ok=True)
    data = b"".join(
        np.asarray(ca.DM(x).full(), dtype=np.float64).flatten(order="F").tobytes()
        for x in inputs
    )
    with tempfile.NamedTemporaryFile(suffix=".bin", delete=False) as fh:
        fh.write(data)
    try:
        out = subprocess.run([str(exe), fh.name, str(inner), str(repeats), str(warmup)],
                             capture_output=True, text=True, check=True)
    finally:
        os.unlink(fh.name)
    return float(out.stdout.strip())
