"""The system C compiler: which one, and the flags a library is compiled with.

Below everything else of :mod:`symse3.codegen`: :func:`symse3.codegen.build` compiles the
generated functions with these flags, :mod:`symse3.codegen.cfunction` its Python extension.
"""

from __future__ import annotations

import functools
import os
import shutil
import subprocess

__all__ = ["CFLAGS", "NATIVE", "NO_INTERPOSITION", "LARGE_SOURCE", "LARGE_OPT", "QUICK_SOURCE",
           "QUICK_OPT", "CompilerNotFound", "find_compiler", "native_target", "compile_flags"]

CFLAGS = ["-O3", "-fPIC", "-shared"]
NATIVE = "-march=native"
#: Lets the compiler inline a library's exported functions into its own callers (the batch
#: loops of symse3.codegen.cfunction): without it a shared library must assume they may be
#: replaced at load time, and the SE(3) exp batch runs 2x slower. Used where the compiler
#: accepts it.
NO_INTERPOSITION = "-fno-semantic-interposition"
#: Sources above this many bytes compile with :data:`LARGE_OPT` instead of ``-O3``: gcc's time
#: on megabytes of straight-line SX code grows much faster at -O3 (the 5.5 MB step of
#: ``symse3.ocp.Planner``: 112 s at -O3 -march=native, 24 s at -O1) for a little speed (its
#: re-solve 10 % faster).
LARGE_SOURCE = 1_000_000
LARGE_OPT = "-O1"
#: ``build(..., quick=True)``: sources above this many bytes whose optimised library is not in
#: the cache yet are compiled at :data:`QUICK_OPT` first (the paper robot's 2.2 MB of per-point
#: OCP functions: 4 s at -O0, 17 s at -O1; their evaluation about 1.3-2x slower at -O0).
QUICK_SOURCE = 100_000
QUICK_OPT = "-O0"


class CompilerNotFound(RuntimeError):
    """No C compiler on this machine."""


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


@functools.cache
def _accepts(cc: str, flag: str) -> bool:
    """Whether ``cc`` compiles a small function with ``flag``."""
    probe = subprocess.run([cc, flag, "-O2", "-c", "-x", "c", "-", "-o", os.devnull],
                           input="double f(double x) { return 2.0 * x; }\n", capture_output=True,
                           text=True)
    return probe.returncode == 0


def compile_flags(cc: str, native: bool = True, source_bytes: int = 0,
                  quick: bool = False) -> list[str]:
    """The flags :func:`build` compiles with: :data:`CFLAGS` (``-O3`` replaced by
    :data:`LARGE_OPT` for sources above :data:`LARGE_SOURCE` bytes, by :data:`QUICK_OPT` if
    ``quick``), :data:`NO_INTERPOSITION` if ``cc`` has it, and ``-march=native`` if asked for
    and ``cc`` has it."""
    flags = list(CFLAGS)
    if quick or source_bytes > LARGE_SOURCE:
        flags = [(QUICK_OPT if quick else LARGE_OPT) if f == "-O3" else f for f in flags]
    if _accepts(cc, NO_INTERPOSITION):
        flags.append(NO_INTERPOSITION)
    return [*flags, NATIVE] if native and native_target(cc) else flags
