"""Generate C from CasADi Functions, compile it, and load it back.

``build([f, g], "name")`` writes ``name.c`` and ``name.h`` with CasADi's CodeGenerator, compiles
them with the system C compiler (``-O3 -fPIC -shared``, plus ``-march=native`` where the compiler
has it: the library is loaded on the machine that built it, and FMA/AVX make the SE(3) maps
10-25 % faster) and loads the library with ``casadi.external``. Libraries are cached by a hash of
the generated source, the compiler command and the CPU that ``-march=native`` resolved to, so an
unchanged function is never recompiled and a cache shared between machines never hands one a
library built for another; the compiled file is moved into place atomically, which makes
concurrent builds of the same source safe.
"""

from __future__ import annotations

import functools
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca

__all__ = ["build", "generate", "CompiledLibrary", "CompilerNotFound", "CompileError", "cache_dir",
           "find_compiler", "compile_flags", "native_target"]

CFLAGS = ["-O3", "-fPIC", "-shared"]
NATIVE = "-march=native"


class CompilerNotFound(RuntimeError):
    """No C compiler on this machine."""


class CompileError(RuntimeError):
    """The C compiler rejected the generated code; the message carries its output."""


def cache_dir() -> Path:
    """Where compiled libraries are kept: ``$SYMSE3_CACHE`` or ``~/.cache/symse3``."""
    root = os.environ.get("SYMSE3_CACHE") or Path.home() / ".cache" / "symse3"
    return Path(root)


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
    cwd = os.getcwd()
    directory.mkdir(parents=True, exist_ok=True)
    try:  # CodeGenerator.generate writes into a prefix directory
        gen.generate(str(directory) + os.sep)
    finally:
        os.chdir(cwd)
    return directory / (name + ".c"), directory / (name + ".h")


def _compile(cc: str, flags: list[str], c_file: Path, library: Path) -> None:
    fd, tmp = tempfile.mkstemp(suffix=".so", dir=library.parent)
    os.close(fd)
    cmd = [cc, *flags, str(c_file), "-o", tmp, "-lm"]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise CompileError(f"{' '.join(cmd)} failed:\n{proc.stderr.strip()}")
        os.replace(tmp, library)  # atomic: a concurrent builder sees the old or the new file
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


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
        out = Path(directory) if directory is not None else cache_dir() / f"{name}-{digest}"
        out.mkdir(parents=True, exist_ok=True)
        c_file, header = out / c_tmp.name, out / h_tmp.name
        library = out / f"{name}-{digest}{'.dll' if sys.platform == 'win32' else '.so'}"
        for src, dst in ((c_tmp, c_file), (h_tmp, header)):
            if not dst.exists() or dst.read_bytes() != src.read_bytes():
                staged = dst.with_suffix(dst.suffix + f".{os.getpid()}.tmp")
                shutil.copyfile(src, staged)
                os.replace(staged, dst)
    if not library.exists():
        _compile(cc, flags, c_file, library)
    loaded = {f.name(): ca.external(f.name(), str(library)) for f in functions}
    return CompiledLibrary(name, c_file, header, library, loaded)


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
    import numpy as np

    lib = build([function], function.name())
    harness = lib.c_file.with_name(f"time_{function.name()}.c")
    exe = lib.c_file.with_name(f"time_{function.name()}")
    text = _HARNESS % {"header": lib.header.name, "f": function.name()}
    if not harness.exists() or harness.read_text() != text:
        harness.write_text(text)
    if not exe.exists() or exe.stat().st_mtime < harness.stat().st_mtime:
        staged = exe.with_name(exe.name + f".{os.getpid()}.tmp")
        cc = find_compiler()
        flags = [f for f in compile_flags(cc) if f not in ("-fPIC", "-shared")]
        cmd = [cc, *flags, str(harness), str(lib.c_file), "-o", str(staged), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise CompileError(f"{' '.join(cmd)} failed:\n{proc.stderr.strip()}")
        os.replace(staged, exe)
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
