"""Generate C from CasADi Functions, compile it, and load it back.

``build([f, g], "name")`` writes ``name.c`` and ``name.h`` with CasADi's CodeGenerator, compiles
them with the system C compiler (``-O3 -fPIC -shared``, ``-O1`` for sources above a megabyte, plus
``-march=native`` where the compiler has it: the library is loaded on the machine that built it, and
FMA/AVX make the SE(3) maps 10-25 % faster) and loads the library with ``casadi.external``.
Libraries are cached by a hash of the generated source, the compiler command and the CPU that
``-march=native`` resolved to, so an unchanged function is never recompiled and a cache shared
between machines never hands one a library built for another; the compiled file is moved into place
atomically, which makes concurrent builds of the same source safe (from threads and from processes).

The cache heals itself (``symse3.codegen._cache``): each library has a SHA-256 stamp; a library
whose stamp does not match (truncated, overwritten) or that fails to load (another architecture,
another compiler's runtime) is rebuilt once, with a one-line :class:`CacheWarning`. Each library
is built under a lock on its cache entry (once, however many threads and processes ask), and
temporary files of an interrupted build are removed by later builds. Code is loaded only from a
cache folder that belongs to the user and that no other account may write; one that cannot be
created, written or trusted falls back to a per-user folder in the system's temporary directory,
else to a private folder, with a warning.

``build(..., quick=True)`` compiles a large library that is not in the cache yet at ``-O0`` first
and leaves the optimised build to a background process (a new robot's first OCP solution).

``build(..., batch=True)`` also compiles a loop over n items per function, which
:func:`batch` loads as a :class:`~symse3.codegen.cfunction.BatchFunction`; :class:`CFunction`
calls one function with numpy buffers (both in ``symse3.codegen.cfunction``). The compiler and
its flags: :mod:`symse3.codegen.compiler`.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import subprocess
import sys
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from symse3.codegen import _cache
from symse3.codegen._cache import CacheWarning, cache_dir
from symse3.codegen.cfunction import BatchFunction, CFunction, batch_source
from symse3.codegen.compiler import (
    CFLAGS,
    LARGE_OPT,
    LARGE_SOURCE,
    NATIVE,
    NO_INTERPOSITION,
    QUICK_OPT,
    QUICK_SOURCE,
    CompilerNotFound,
    compile_flags,
    find_compiler,
    native_target,
)

__all__ = ["build", "cached", "quick_builds", "batch", "generate", "optimised",
           "CompiledLibrary", "CFunction", "BatchFunction",
           "CompilerNotFound", "CompileError", "LoadError", "CacheWarning", "cache_dir",
           "find_compiler", "compile_flags", "native_target", "CFLAGS", "NATIVE",
           "NO_INTERPOSITION", "LARGE_SOURCE", "LARGE_OPT", "QUICK_SOURCE", "QUICK_OPT"]

class CompileError(RuntimeError):
    """The C compiler rejected the generated code; the message carries its output."""


class LoadError(RuntimeError):
    """A freshly compiled library could not be loaded (after the one rebuild of a bad cache)."""


@dataclass
class CompiledLibrary:
    """Loaded generated code: ``lib["f"]`` (or ``lib.f``) is the compiled ``casadi.Function``."""

    name: str
    c_file: Path
    header: Path
    library: Path
    functions: dict[str, ca.Function] = field(default_factory=dict)
    #: for a quick build (``build(quick=True)``), the optimised library being compiled
    optimised: Path | None = None

    def upgraded(self) -> CompiledLibrary | None:
        """For a quick build whose optimised library has landed in the cache since: that
        library, loaded (the same functions); else None. Cheap enough to ask before every
        call of a long-lived object (one file test). A landed library that is damaged or does
        not load is not taken, and not asked for again: the quick one goes on serving (the
        next build repairs the cache)."""
        if self.optimised is None or not self.optimised.exists():
            return None
        library, self.optimised = self.optimised, None    # asked once it has landed
        if _cache.damage(library) is not None:
            return None
        try:
            loaded = _load(list(self.functions.values()), library)
        except RuntimeError:
            return None
        folder = library.parent
        return CompiledLibrary(self.name, folder / self.c_file.name, folder / self.header.name,
                               library, loaded)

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


def generate(functions, name: str, directory, batch: bool = False) -> tuple[Path, Path]:
    """Write ``<name>.c`` and ``<name>.h`` for the functions into ``directory`` (no compiler
    needed); returns their paths. :func:`build` compiles what this writes. ``batch``: append
    the ``<f>_batch`` loop of each function (:class:`~symse3.codegen.cfunction.BatchFunction`)."""
    if isinstance(functions, ca.Function):
        functions = [functions]
    directory = Path(directory)
    gen = ca.CodeGenerator(name + ".c", {"with_header": True, "with_mem": False})
    for f in functions:
        gen.add(f)
    directory.mkdir(parents=True, exist_ok=True)
    gen.generate(str(directory) + os.sep)  # the argument is a prefix: the folder, with a slash
    c_file = directory / (name + ".c")
    if batch:
        with c_file.open("a") as fh:
            fh.writelines(batch_source(f) for f in functions)
    return c_file, directory / (name + ".h")


def _compile(cc: str, flags: list[str], c_file: Path, library: Path) -> None:
    """Compile ``c_file`` into ``library`` and stamp it with its SHA-256, both moved into place
    atomically (the stamp first: a reader never sees a new library with an old stamp)."""
    staged = _cache.staging(library)
    cmd = [cc, *flags, str(c_file), "-o", str(staged), "-lm"]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise CompileError(f"{' '.join(cmd)} failed:\n{proc.stderr.strip()}")
        _cache.write_atomic(_cache.stamp(library), _cache.digest(staged).encode())
        _cache.replace(staged, library)
    finally:
        staged.unlink(missing_ok=True)


def _load(functions, library: Path) -> dict[str, ca.Function]:
    return {f.name(): ca.external(f.name(), str(library)) for f in functions}


def _first_line(err: Exception) -> str:
    lines = [ln.strip() for ln in str(err).splitlines() if ln.strip()]
    return next((ln for ln in reversed(lines) if "cannot open" in ln or "error" in ln.lower()),
                lines[-1] if lines else type(err).__name__)


def build(functions, name: str, directory=None, native: bool = True,
          batch: bool = False, quick: bool = False) -> CompiledLibrary:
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
    batch : bool
        Also compile each function's ``<f>_batch`` loop (for :func:`batch`).
    quick : bool
        For a source above :data:`QUICK_SOURCE` bytes whose optimised library is not in the
        cache yet: compile it at :data:`QUICK_OPT` now (seconds instead of tens of seconds),
        and the optimised library in a background process at low priority
        (``symse3.codegen._background``). The quick library serves the calls of this process;
        a later build finds the optimised one. The results agree to rounding (the compilers
        order floating-point operations differently). The environment variable
        ``SYMSE3_QUICK=0`` turns this off (the benchmarks do: they time optimised code).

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
    with tempfile.TemporaryDirectory() as tmp:
        c_tmp, h_tmp = generate(functions, name, Path(tmp), batch)
        files = {c_tmp.name: c_tmp.read_bytes(), h_tmp.name: h_tmp.read_bytes()}
    size = sum(map(len, files.values()))
    flags = compile_flags(cc, native, size)
    root = None if directory is not None else cache_dir()
    out, library = _place(name, files, cc, flags, directory, root)
    sources = {out / file: data for file, data in files.items()}
    optimised = None
    if (quick and quick_builds() and root is not None
            and size > QUICK_SOURCE and not library.exists()
            and _optimise_later(cc, flags, sources, library)):
        flags, optimised = compile_flags(cc, native, size, quick=True), library
        out, library = _place(name, files, cc, flags, None, root)
        sources = {out / file: data for file, data in files.items()}
    if root is not None:
        _cache.sweep(root)  # interrupted builds of other libraries (their keys may differ)
    c_file, header = sources
    for attempt in range(2):
        try:
            with _cache.entry(out):
                _write_sources(sources, warn=root is not None)
                loaded = _load_healed(functions, cc, flags, c_file, library)
            return CompiledLibrary(name, c_file, header, library, loaded, optimised)
        except (CompileError, OSError):
            if attempt or c_file.exists():
                raise
            # the folder was deleted while the compiler ran ("delete the cache at any time"):
            # build once more


def cached(functions, name: str, native: bool = True) -> CompiledLibrary | None:
    """The optimised library that :func:`build` would return for ``functions``, loaded, if it
    is in the cache already; else None (nothing is compiled: a caller can serve its calls
    otherwise meanwhile and build in the background)."""
    functions = [functions] if isinstance(functions, ca.Function) else list(functions)
    cc = find_compiler()
    with tempfile.TemporaryDirectory() as tmp:
        c_tmp, h_tmp = generate(functions, name, Path(tmp))
        files = {c_tmp.name: c_tmp.read_bytes(), h_tmp.name: h_tmp.read_bytes()}
    flags = compile_flags(cc, native, sum(map(len, files.values())))
    out, library = _place(name, files, cc, flags, None, cache_dir())
    if not library.exists() or _cache.damage(library) is not None:
        return None
    try:
        loaded = _load(functions, library)
    except RuntimeError:
        return None
    return CompiledLibrary(name, out / c_tmp.name, out / h_tmp.name, library, loaded)


def quick_builds() -> bool:
    """Whether quick builds are on (``build(quick=True)``; off under ``SYMSE3_QUICK=0`` and
    within :func:`optimised`)."""
    return os.environ.get("SYMSE3_QUICK", "1") != "0"


@contextlib.contextmanager
def optimised():
    """Within: :func:`build` compiles optimised libraries even when asked for a quick build
    (``SYMSE3_QUICK=0`` for the duration), for code that is about to be timed."""
    before = os.environ.get("SYMSE3_QUICK")
    os.environ["SYMSE3_QUICK"] = "0"
    try:
        yield
    finally:
        if before is None:
            del os.environ["SYMSE3_QUICK"]
        else:
            os.environ["SYMSE3_QUICK"] = before


def _place(name: str, files: dict[str, bytes], cc: str, flags: list[str], directory, root):
    """The folder and library path of a build, named by a key of the source, the compiler
    command and the CPU that ``-march=native`` resolves to: ``directory``, or a folder of the
    cache ``root``."""
    target = native_target(cc) if NATIVE in flags else ""
    key = b"".join(files.values()) + " ".join([cc, *flags, target]).encode()
    digest = hashlib.sha256(key).hexdigest()[:16]
    out = Path(directory) if directory is not None else root / f"{name}-{digest}"
    return out, out / f"{name}-{digest}{'.dll' if sys.platform == 'win32' else '.so'}"


def _optimise_later(cc: str, flags: list[str], sources: dict[Path, bytes],
                    library: Path) -> bool:
    """Write the sources of ``library`` into its cache entry and start its compile in a
    background process (``symse3.codegen._background``); True if it is started or already
    under way in another process, False where no process can be started."""
    with _cache.entry(library.parent, blocking=False) as free:
        if not free:
            return True  # another process holds the entry: it is compiling this library
        _write_sources(sources, warn=True)
    c_file = next(path for path in sources if path.suffix == ".c")
    # the child imports this symse3, wherever it was imported from
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    try:
        subprocess.Popen([sys.executable, "-m", "symse3.codegen._background", cc, str(c_file),
                          str(library), *flags], stdin=subprocess.DEVNULL,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    except OSError:
        return False
    return True


def _write_sources(sources: dict[Path, bytes], warn: bool) -> None:
    """Put the generated C and header in place; a cached copy that differs is damaged."""
    for path, data in sources.items():
        old = _cache.read(path)
        if old == data:
            continue
        if warn and (old is not None or path.exists()):
            warnings.warn(f"symse3: rewriting the damaged cached source {path}", CacheWarning,
                          stacklevel=4)
        _cache.write_atomic(path, data)


def _load_healed(functions, cc: str, flags: list[str], c_file: Path, library: Path) -> dict:
    """Load the functions from ``library``, compiling it first if it is missing; a cached
    library that is damaged or does not load is rebuilt once, with a :class:`CacheWarning`."""
    fresh = not library.exists()
    if fresh:
        _compile(cc, flags, c_file, library)
    reason = None if fresh else _cache.damage(library)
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


def batch(function: ca.Function, name: str | None = None, directory=None,
          native: bool = True, quick: bool = False) -> BatchFunction:
    """``function`` compiled with its batch loop (:func:`build` with ``batch=True``, cached;
    ``quick`` as there), loaded as a :class:`~symse3.codegen.cfunction.BatchFunction`: n
    evaluations in one C call.

    >>> import numpy as np
    >>> from symse3 import se3
    >>> f = batch(se3.exp.function())
    >>> xi = np.array([[0, 0, 1.0, 1, 0, 0], [0, 0, 2.0, 0, 1, 0]])
    >>> (pose,) = f.evaluate(2, [xi], [6])   # 16 nonzeros per item, column-major
    >>> np.allclose(pose[1].reshape(4, 4).T, se3.exp(xi[1]))
    True
    """
    lib = build([function], name or function.name(), directory, native, batch=True, quick=quick)
    return BatchFunction(lib.library, function)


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
    with _cache.entry(lib.c_file.parent):
        if _cache.read(harness) != text.encode():
            _cache.write_atomic(harness, text.encode())
        if not exe.is_file() or exe.stat().st_mtime < harness.stat().st_mtime:
            staged = _cache.staging(exe)
            cc = find_compiler()
            size = lib.c_file.stat().st_size + lib.header.stat().st_size  # as build() keyed it
            flags = [f for f in compile_flags(cc, source_bytes=size)
                     if f not in ("-fPIC", "-shared")]
            cmd = [cc, *flags, str(harness), str(lib.c_file), "-o", str(staged), "-lm"]
            try:
                proc = subprocess.run(cmd, capture_output=True, text=True)
                if proc.returncode != 0:
                    raise CompileError(f"{' '.join(cmd)} failed:\n{proc.stderr.strip()}")
                _cache.replace(staged, exe)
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
