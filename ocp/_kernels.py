"""Stage kernels: the small SX functions that a horizon loop maps over its stages, compiled once
per problem shape instead of once per horizon length.

A structured solver (:mod:`symse3.ocp.interior`, :mod:`symse3.ocp.riccati`) is an MX graph whose
leaves are maps and accumulations of per-stage SX functions. Generating the whole graph to C
makes one library per horizon N. Here only the leaves are generated: :func:`build` runs the
graph's builder twice, first collecting every function passed through :func:`kernel` (they do
not depend on N), then, with those functions compiled into one library (cached on disk by
content: the same for every N), building the graph again on the compiled leaves. The graph
itself runs in CasADi's virtual machine, whose nodes on whole (rows, N) matrices cost little
next to the stage arithmetic. Without a C compiler the leaves stay SX (same results, slower).
"""

from __future__ import annotations

import contextlib
import hashlib
import threading
import warnings

import casadi as ca
import numpy as np

from symse3 import codegen

__all__ = ["kernel", "build", "numpy_function"]

_local = threading.local()


def kernel(f: ca.Function) -> ca.Function:
    """``f`` as a stage kernel: itself outside :func:`build`; inside, renamed by its content
    (collected on the first pass) or its compiled counterpart (on the second)."""
    registry = getattr(_local, "registry", None)
    return f if registry is None else registry.use(f)


class _Registry:
    def __init__(self, library=None):
        self.functions: dict[str, ca.Function] = {}
        self.library = library

        self._seen: dict[int, tuple[ca.Function, str]] = {}

    def use(self, f: ca.Function) -> ca.Function:
        if not f.is_a("SXFunction"):
            return f                    # already compiled (or an MX graph of its own)
        if id(f) not in self._seen:     # (f is kept, so its id is not reused)
            digest = hashlib.sha256(f.serialize().encode()).hexdigest()[:10]
            self._seen[id(f)] = (f, f"{f.name()}_{digest}")
        name = self._seen[id(f)][1]
        if self.library is not None:
            return self.library[name]
        if name not in self.functions:
            args = f.sx_in()
            self.functions[name] = ca.Function(name, args, f.call(args, True), f.name_in(),
                                               f.name_out())
        return self.functions[name]


@contextlib.contextmanager
def _active(registry: _Registry):
    previous = getattr(_local, "registry", None)
    _local.registry = registry
    try:
        yield registry
    finally:
        _local.registry = previous


def build(builder, name: str):
    """``builder(compiled)`` (a function returning casadi.Functions) with its kernels compiled:
    the library ``name`` (one per set of kernels, whatever the horizon) and the result of the
    second pass, ``builder(True)``; the first, ``builder(False)``, only collects the kernels
    (other leaves, e.g. a library still being compiled in another thread, may be SX there).
    Without a C compiler: the result of one pass on SX kernels, with a RuntimeWarning."""
    with _active(_Registry()) as collected:
        first = builder(False)
    if not collected.functions:
        return first
    try:
        library = codegen.build(list(collected.functions.values()), name, quick=True)
    except codegen.CompilerNotFound:
        warnings.warn(f"no C compiler: {name} runs in CasADi's virtual machine (slower)",
                      RuntimeWarning, stacklevel=2)
        return first
    with _active(_Registry(library)):
        return builder(True)


def numpy_function(f: ca.Function, keep=()):
    """A call of ``f`` (in CasADi's virtual machine) that takes numpy arrays (or casadi.DM)
    and returns numpy arrays, except the outputs of index in ``keep``: casadi.DM, to be passed
    back to such a call (a numpy <-> DM conversion costs about 1 ms per 20,000 numbers)."""
    def call(*args):
        return [v if i in keep else np.array(v) for i, v in enumerate(f.call(list(args)))]
    call.function = f
    return call
