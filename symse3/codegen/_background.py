"""The optimised compile that ``symse3.codegen.build(..., quick=True)`` leaves to a background
process: ``python -m symse3.codegen._background CC C_FILE LIBRARY FLAG...``.

It runs at low priority (nice 10), under the lock of the library's cache entry (one compile
however many processes start one), and gives up silently: nobody waits for it, and a process
that finds no optimised library loads the quick one from the cache and starts another.
"""

from __future__ import annotations

import contextlib
import os
import sys
from pathlib import Path

from symse3 import codegen
from symse3.codegen import _cache


def finish(cc: str, c_file: Path, library: Path, flags: list[str]) -> None:
    """Compile ``c_file`` into ``library`` unless another process has done it meanwhile."""
    with _cache.entry(library.parent):
        if not library.exists() and c_file.exists():
            codegen._compile(cc, flags, c_file, library)


if __name__ == "__main__":
    with contextlib.suppress(Exception):
        if hasattr(os, "nice"):  # not on Windows
            os.nice(10)
        cc, c_file, library, *flags = sys.argv[1:]
        finish(cc, Path(c_file), Path(library), flags)
