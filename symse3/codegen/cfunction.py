"""Generated C called from Python through ctypes, with numpy buffers and no conversions.

``casadi.external`` converts every input and output to ``casadi.DM`` (20-30 us per call, and for
the tables of a long simulation more than the simulation itself). Here float64 numpy arrays are
handed to the generated code directly:

* :class:`CFunction`: one call of a function, ``f(*inputs) -> [outputs]`` (column-major);
* :class:`BatchFunction`: n evaluations in one call of the ``<f>_batch`` loop that
  ``symse3.codegen.build(..., batch=True)`` appends to the generated C (any n; an input of
  stride 0 is shared by every item, which is how a single argument broadcasts against a batch);
  its :meth:`BatchFunction.caller` is a one-item call from a small CPython extension
  (``symse3/codegen/_fastcall.c``, compiled once per Python and numpy version): about a microsecond
  where going through ctypes and numpy costs several.

Both are safe to call from several threads at once: each thread gets its own work arrays (the
generated code keeps no other state, docs/concurrency.md).
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import importlib.machinery
import importlib.util
import subprocess
import sys
import sysconfig
import threading
import warnings
from pathlib import Path

import casadi as ca
import numpy as np

from symse3._threads import PerThread
from symse3.codegen import _cache, compiler

__all__ = ["CFunction", "BatchFunction", "batch_source", "fastcall_module"]


def _dense(function: ca.Function, what: str) -> None:
    for sp in [function.sparsity_in(i) for i in range(function.n_in())] + \
            [function.sparsity_out(i) for i in range(function.n_out())]:
        if not sp.is_dense():
            raise ValueError(f"{function.name()}: {what} needs dense inputs and outputs")


def _work_sizes(dll, name: str) -> list[int]:
    """(n_arg, n_res, n_iw, n_w) of a generated function, at least 1 each."""
    int_size = getattr(dll, f"{name}_casadi_int_size", None)
    if int_size is not None and int_size() != ctypes.sizeof(ctypes.c_longlong):
        raise RuntimeError(f"{name}: unexpected casadi_int size {int_size()}")
    sizes = [ctypes.c_longlong() for _ in range(4)]
    getattr(dll, f"{name}_work")(*[ctypes.byref(v) for v in sizes])
    return [max(v.value, 1) for v in sizes]


class CFunction:
    """A compiled ``casadi.Function`` of a :func:`symse3.codegen.build` library, called
    through ctypes with numpy buffers: ``f(*inputs) -> [outputs]`` (dense, float64,
    column-major). Thread-safe (per-thread work arrays)."""

    def __init__(self, library, function: ca.Function):
        self.function = function
        name = function.name()
        _dense(function, "CFunction")
        self._dll = ctypes.CDLL(str(library))
        self._sizes = _work_sizes(self._dll, name)
        self._entry = getattr(self._dll, name)
        self._entry.restype = ctypes.c_int
        self._work = PerThread(self._allocate)
        # the shapes, read once: each query of a casadi.Function costs microseconds, which a
        # per-step call (a loop around another plant) would pay ten times
        self._name = name
        self._inputs = [(function.name_in(i), function.size_in(i), function.numel_in(i))
                        for i in range(function.n_in())]
        self._outputs = [function.size_out(i) for i in range(function.n_out())]

    def _allocate(self):
        """This thread's pointer arrays and integer and real work arrays."""
        n_arg, n_res, n_iw, n_w = self._sizes
        iw, w = np.zeros(n_iw, dtype=np.int64), np.zeros(n_w)
        return ((ctypes.c_void_p * n_arg)(), (ctypes.c_void_p * n_res)(), iw, w,
                iw.ctypes.data_as(ctypes.c_void_p), w.ctypes.data_as(ctypes.c_void_p))

    def __call__(self, *args) -> list[np.ndarray]:
        name = self._name
        if len(args) != len(self._inputs):
            raise TypeError(f"{name}: expected {len(self._inputs)} inputs, got {len(args)}")
        arg, res, _, _, iw, w = self._work.get()
        ins = []
        for i, (a, (arg_name, shape, numel)) in enumerate(zip(args, self._inputs, strict=True)):
            x = np.asarray(a, dtype=np.float64)
            if x.size != numel:
                raise ValueError(f"{name}: input {arg_name} needs {numel} numbers {shape}, got "
                                 f"shape {x.shape}")
            ins.append(np.asfortranarray(x.reshape(shape, order="F")))
            arg[i] = ins[-1].ctypes.data
        outs = [np.zeros(shape, order="F") for shape in self._outputs]
        for i, o in enumerate(outs):
            res[i] = o.ctypes.data
        status = self._entry(arg, res, iw, w, 0)
        if status != 0:
            raise RuntimeError(f"{name}: the generated code returned {status}")
        return outs


_BATCH = r"""
/* symse3: n evaluations of %(f)s. Input i of item k is arg[i] + k * arg_stride[i] (stride 0:
   one input shared by every item), output j is res[j] + k * res_stride[j]. Returns 0, or k + 1
   if the evaluation of item k failed. */
CASADI_SYMBOL_EXPORT casadi_int %(f)s_batch(casadi_int n, const casadi_real** arg,
    const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride,
    casadi_int* iw, casadi_real* w) {
  const casadi_real* a[%(sz_arg)d];
  casadi_real* r[%(sz_res)d];
  casadi_int i, k;
  for (k = 0; k < n; ++k) {
    for (i = 0; i < %(n_in)d; ++i) a[i] = arg[i] + k * arg_stride[i];
    for (i = 0; i < %(n_out)d; ++i) r[i] = res[i] + k * res_stride[i];
    if (%(f)s(a, r, iw, w, 0)) return k + 1;
  }
  return 0;
}
/* the same with its seven arguments in one array: a call from Python then converts one
   argument instead of seven */
CASADI_SYMBOL_EXPORT casadi_int %(f)s_batch_packed(void* const* p) {
  return %(f)s_batch(*(const casadi_int*)p[0], (const casadi_real**)p[1],
                     (const casadi_int*)p[2], (casadi_real**)p[3], (const casadi_int*)p[4],
                     (casadi_int*)p[5], (casadi_real*)p[6]);
}
"""


def batch_source(function: ca.Function) -> str:
    """The C of ``<f>_batch`` (:class:`BatchFunction`), appended to the generated C of f."""
    return _BATCH % {"f": function.name(), "n_in": function.n_in(), "n_out": function.n_out(),
                     "sz_arg": max(function.sz_arg(), 1), "sz_res": max(function.sz_res(), 1)}


class BatchFunction:
    """n evaluations of a compiled ``casadi.Function`` in one C call (``<f>_batch``).

    ``evaluate(n, inputs, strides)``: ``inputs[i]`` a C-contiguous float64 array holding item k's
    values of input i (its nonzeros, column-major) at offset ``k * strides[i]`` (0: the same for
    every item); returns the outputs as arrays of shape (n, nnz_j). Built by
    :func:`symse3.codegen.batch`. Thread-safe (per-thread work arrays).
    """

    def __init__(self, library, function: ca.Function):
        self.function = function
        name = function.name()
        _dense(function, "BatchFunction")
        self._dll = ctypes.CDLL(str(library))
        self._sizes = _work_sizes(self._dll, name)
        self._entry = getattr(self._dll, f"{name}_batch")
        self._entry.restype = ctypes.c_longlong
        self._entry.argtypes = [ctypes.c_longlong] + [ctypes.c_void_p] * 6
        self.n_in, self.n_out = function.n_in(), function.n_out()
        self.nnz_out = [function.nnz_out(j) for j in range(self.n_out)]
        self._work = PerThread(self._allocate)
        self._single = PerThread(self._allocate_single)

    def _allocate(self):
        _, _, n_iw, n_w = self._sizes
        arg = (ctypes.c_void_p * max(self.n_in, 1))()
        res = (ctypes.c_void_p * max(self.n_out, 1))()
        arg_stride = np.zeros(max(self.n_in, 1), dtype=np.int64)
        res_stride = np.array(self.nnz_out or [0], dtype=np.int64)
        iw, w = np.zeros(n_iw, dtype=np.int64), np.zeros(n_w)
        pointers = [ctypes.addressof(arg), arg_stride.ctypes.data, ctypes.addressof(res),
                    res_stride.ctypes.data, iw.ctypes.data, w.ctypes.data]
        return arg, arg_stride, res, (arg_stride, res_stride, iw, w), pointers

    def _allocate_single(self):
        """Staging arrays whose addresses are set once: for one item, copying the values in and
        out costs less than handing over the addresses of new arrays (0.3 us vs 1.5 us each),
        and the seven arguments of the loop are packed into one array."""
        f = self.function
        ins = [np.zeros(max(f.nnz_in(i), 1)) for i in range(self.n_in)]
        outs = [np.zeros(max(m, 1)) for m in self.nnz_out]
        arg = (ctypes.c_void_p * max(self.n_in, 1))(*[x.ctypes.data for x in ins])
        res = (ctypes.c_void_p * max(self.n_out, 1))(*[o.ctypes.data for o in outs])
        strides = np.zeros(max(self.n_in, 1), dtype=np.int64)
        one = np.ones(1, dtype=np.int64)
        iw, w = np.zeros(self._sizes[2], dtype=np.int64), np.zeros(self._sizes[3])
        packed = (ctypes.c_void_p * 7)(
            one.ctypes.data, ctypes.addressof(arg), strides.ctypes.data, ctypes.addressof(res),
            strides.ctypes.data, iw.ctypes.data, w.ctypes.data)
        entry = self._dll[f"{self.function.name()}_batch_packed"]  # without argtypes: no checks
        entry.restype = ctypes.c_longlong
        keep = (arg, res, strides, one, iw, w, packed)  # alive as long as the pointers
        return ins, outs, keep, entry, ctypes.byref(packed)

    def call1(self, inputs) -> list[np.ndarray]:
        """One item: ``inputs`` arrays of its nonzeros (any shape, that many entries in order);
        returns this thread's staging arrays of the outputs, overwritten by its next call
        (copy what you keep)."""
        ins, outs, _, entry, packed = self._single.get()
        for buf, x in zip(ins, inputs, strict=False):  # (the caller passes one per input)
            buf[...] = x if x.ndim == 1 else x.reshape(-1)
        if entry(packed):
            raise RuntimeError(f"{self.function.name()}: the generated code failed")
        return outs

    def caller(self, inputs, outputs):
        """A one-item call of the function from C (:func:`fastcall_module`), or None where the
        extension cannot be built: ``caller(*arrays)`` returns a tuple of new outputs (a float
        for ``()``), or None if an input is not of its one-value shape. ``inputs``: (rows, cols)
        per input, cols = 0 for a vector (n,) or (n, 1) or a scalar (1, 0); ``outputs``: the
        numpy shape of each output (row-major, as the function writes it)."""
        module = fastcall_module()
        if module is None:
            return None
        address = ctypes.cast(getattr(self._dll, self.function.name()), ctypes.c_void_p).value
        return module.Caller(address, tuple(inputs), tuple(outputs), tuple(self._sizes))

    def evaluate(self, n: int, inputs, strides, outputs=None) -> list[np.ndarray]:
        """Outputs (n, nnz_j) of n items; ``outputs`` may be preallocated C-contiguous arrays of
        that size. Raises RuntimeError if the generated code reports a failure."""
        arg, arg_stride, res, _, pointers = self._work.get()
        inputs = [np.ascontiguousarray(x, dtype=np.float64) for x in inputs]  # alive until done
        for i, (x, stride) in enumerate(zip(inputs, strides, strict=True)):
            arg[i] = x.ctypes.data
            arg_stride[i] = stride
        if outputs is None:
            outputs = [np.empty((n, m)) for m in self.nnz_out]
        for j, o in enumerate(outputs):
            res[j] = o.ctypes.data
        failed = self._entry(n, *pointers)
        if failed:
            raise RuntimeError(f"{self.function.name()}: the generated code failed at item "
                               f"{failed - 1}")
        return outputs


_FASTCALL = Path(__file__).with_name("_fastcall.c")


# sysconfig fills its table on first use, not atomically: a thread that asks while another
# fills it can read None (seen in a Dask worker whose 4 threads made their first numeric call
# at once). Filled here, under the import lock, before any thread can ask.
sysconfig.get_config_vars()
_FASTCALL_LOCK = threading.Lock()


def fastcall_module():
    """The extension ``symse3.codegen._fastcall`` (:meth:`BatchFunction.caller`), compiled from
    ``_fastcall.c`` into the cache (keyed by the source, Python's and numpy's versions and the
    compiler flags) on first use; None where it cannot be (no compiler or no Python headers):
    the callers then use ctypes."""
    with _FASTCALL_LOCK:  # one build per process, whichever thread asks first
        return _fastcall_module()


@functools.cache
def _fastcall_module():
    try:
        cc = compiler.find_compiler()
    except compiler.CompilerNotFound:
        return None
    include = [sysconfig.get_paths()["include"], np.get_include()]
    flags = [f for f in compiler.compile_flags(cc) if f != "-shared"] + ["-shared"]
    key = _FASTCALL.read_bytes() + " ".join([sys.version, np.__version__, cc, *flags,
                                             *include]).encode()
    folder = _cache.cache_dir() / f"fastcall-{hashlib.sha256(key).hexdigest()[:16]}"
    library = folder / ("_fastcall" + importlib.machinery.EXTENSION_SUFFIXES[0])
    with _cache.entry(folder):
        reason = _cache.damage(library) if library.exists() else None
        if reason is not None:
            warnings.warn(f"symse3: rebuilding the cached extension {library}: {reason}",
                          _cache.CacheWarning, stacklevel=3)
        if reason is not None or not library.exists():
            staged = _cache.staging(library)
            cmd = [cc, *flags, *[f"-I{d}" for d in include], str(_FASTCALL), "-o", str(staged)]
            try:
                if subprocess.run(cmd, capture_output=True, text=True).returncode != 0:
                    return None
                _cache.write_atomic(_cache.stamp(library), _cache.digest(staged).encode())
                _cache.replace(staged, library)
            finally:
                staged.unlink(missing_ok=True)
    spec = importlib.util.spec_from_file_location(
        "symse3.codegen._fastcall", library, loader=importlib.machinery.ExtensionFileLoader(
            "symse3.codegen._fastcall", str(library)))
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    except ImportError:
        return None
    return module
