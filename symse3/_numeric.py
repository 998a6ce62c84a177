"""The numeric front door of a dual function: checked numbers in, numpy out, batches included.

:class:`FrontDoor` evaluates an expression builder (the one that ``symse3._dual.dual`` makes
dual) on numbers. Each argument may carry leading batch dimensions (``(n, 6)`` twists,
``(n, 4, 4)`` poses, ``(n,)`` scalars, or any ``(..., 6)``); the leading shapes broadcast against
each other as in numpy, and the results have the broadcast leading shape. A single argument
against a batch costs nothing: it is passed with stride 0. The whole batch is one call:

* of generated C (``symse3.codegen.batch``; compiled on first use, cached on disk): the
  builder's expression, with the input checks computed in the same C, per item;
* or, where there is no C compiler, of CasADi's virtual machine (a ``map`` of the same
  Function), with a one-time warning.

A batch gives, bit for bit, the results of per-item calls: both run the same code. The
expression evaluated is the builder's, wrapped so that matrices are read and written in numpy's
row-major layout (no transposes in Python) and so that one more output, ``status``, flags per
item what the input checks of ``symse3._checks.check_numeric`` would reject (non-finite numbers,
a non-orthonormal rotation, an angle beyond the exponential's range), a non-finite result, or a
documented singularity of the map. Only flagged items go through the Python checks, which then
raise the error that names the argument and the reason.
"""

from __future__ import annotations

import functools
import math
import threading
import warnings

import casadi as ca
import numpy as np

from symse3._checks import ORTHONORMAL_TOL, as_floats, check_numeric, spec
from symse3._series import MAX_ANGLE

__all__ = ["FrontDoor", "NumericWarning", "batch_backend"]

_DBL_MAX = float(np.finfo(float).max)
# status bits
_BAD_NUMBER, _BAD_DOMAIN, _BAD_RESULT, _SINGULAR = 1.0, 2.0, 4.0, 8.0


class NumericWarning(UserWarning):
    """Numeric calls fall back to CasADi's virtual machine (no C compiler)."""


def _is_bad_number(x):
    """1 if an entry of x is inf or NaN, entry by entry (NaN fails every comparison): a test of
    their sum would also flag finite numbers whose sum overflows, as 1e308 + 1e308."""
    x = ca.vec(x)
    return ca.sum1(ca.fabs(x) <= _DBL_MAX) < x.numel()


def _off(A, B, tol: float):
    """1 if |A - B| > tol in the Frobenius norm: a superset of max |A - B| > tol (the Python
    check's), without the jumps of a running maximum; the Python check decides the rest."""
    return ca.sumsqr(A - B) > tol * tol


def _is_bad_rotation(R, tol: float):
    G = R.T @ R
    gram = ca.vertcat(G[0, 0] - 1, G[1, 1] - 1, G[2, 2] - 1, G[0, 1], G[0, 2], G[1, 2])
    return ca.logic_or(ca.sumsqr(gram) > tol * tol, ca.fabs(ca.det(R) - 1) > tol)


def _is_out_of_domain(kind: str, x, tol: float):
    """1 where ``symse3._checks.check_numeric`` may reject the (finite) value x of this kind: at
    least where it does (the checks in C are a branch-free superset; flagged items go through
    the Python check)."""
    if kind == "rot":
        return _is_bad_rotation(x, tol)
    if kind == "pose":
        return ca.logic_or(_off(x[3, :], ca.DM([[0, 0, 0, 1]]), tol),
                           _is_bad_rotation(x[:3, :3], tol))
    if kind == "se3mat":
        return ca.logic_or(_off(x[3, :], ca.DM.zeros(1, 4), tol),
                           _off(x[:3, :3], -x[:3, :3].T, tol))
    if kind in ("rotvec", "twist"):
        return ca.sumsqr(x[:3]) > MAX_ANGLE * MAX_ANGLE
    return ca.SX(0)


class FrontDoor:
    """Numeric calls of ``builder`` (arguments of the given kinds; see ``symse3._checks.spec``).

    ``singular``: optional ``(predicate, reason)``; ``predicate(*symbols)`` is 1 where the map is
    singular (documented there), and a numeric call there raises ValueError with ``reason``.
    """

    def __init__(self, builder, kinds, names, fname: str, singular=None):

        self.builder, self.kinds, self.names, self.fname = builder, tuple(kinds), names, fname
        self.singular = singular
        self.shapes = [spec(k)[0] for k in kinds]
        self.sizes = [r * c for r, c in self.shapes]
        # the shapes of one value: (n,) or (n, 1) for a vector, () or (1, 1) for a scalar
        self._single = [{(), (1, 1)} if (r, c) == (1, 1) else ({(r,), (r, 1)} if c == 1
                                                                else {(r, c)})
                        for r, c in self.shapes]
        self._lock = threading.Lock()
        self._backend = None
        self._call1 = self._first_call1  # replaced by the backend's call1 once it is built
        self._fast = self._first_fast  # replaced by the C one-item caller once it is built

    # -- the Function -----------------------------------------------------------------------

    @functools.cached_property
    def function(self) -> ca.Function:
        """``(x_1, ..., x_m) -> (y_1, ..., y_k, status)``: flat row-major inputs and outputs."""

        flat = [ca.SX.sym(n, size) for n, size in zip(self.names, self.sizes, strict=True)]
        # the matrix whose row-major entries are x: reshape fills columns, so read transposed
        args = [x if c == 1 else ca.reshape(x, c, r).T
                for x, (r, c) in zip(flat, self.shapes, strict=True)]
        out = self.builder(*args)
        outs = [ca.densify(ca.SX(o)) for o in (out if isinstance(out, tuple) else (out,))]
        self.out_shapes = [o.shape for o in outs]
        bad_number = sum((_is_bad_number(x) for x in flat), ca.SX(0)) > 0
        bad_domain = sum((_is_out_of_domain(k, a, ORTHONORMAL_TOL)
                          for k, a in zip(self.kinds, args, strict=True)), ca.SX(0)) > 0
        bad_result = sum((_is_bad_number(o) for o in outs), ca.SX(0)) > 0
        status = _BAD_NUMBER * bad_number + _BAD_DOMAIN * bad_domain + _BAD_RESULT * bad_result
        if self.singular is not None:
            status = status + _SINGULAR * (self.singular[0](*args) > 0)
        return ca.Function(f"{self.fname}_numeric", flat,
                           [ca.vec(o.T) for o in outs] + [status],
                           self.names, [f"o{i}" for i in range(len(outs))] + ["status"])

    def backend(self):
        """The generated-C batch loop of :attr:`function` (compiled once, cached on disk), or
        CasADi's virtual machine when there is no C compiler."""
        if self._backend is None:
            with self._lock:
                if self._backend is None:
                    self._backend = _compile(self.function)
        return self._backend

    def _first_fast(self, *args):
        """Build the C one-item caller (``symse3.codegen.cfunction.BatchFunction.caller``) and
        use it; where there is none (no extension, or the virtual machine), the Python path."""
        backend = self.backend()
        make = getattr(backend, "caller", None)
        caller = None
        if make is not None:
            ins = [(r, 0) if c == 1 else (r, c) for r, c in self.shapes]
            caller = make(ins, [() if tail is None else tail for tail in self._tails] + [()])
        self._fast = caller if caller is not None else _no_fast_path
        return self._fast(*args)

    def _first_call1(self, flats):
        backend = self.backend()
        self._call1 = backend.call1
        return backend.call1(flats)

    # -- a call -----------------------------------------------------------------------------

    def __call__(self, *args):
        # one value per argument: the C caller does it all (about a microsecond)
        res = self._fast(*args)
        if res is not None:
            if res[-1] != 0.0:  # the status (NaN counts as nonzero)
                self._diagnose([(np.asarray(a, dtype=float), None) for a in args], (), [0],
                               res[-1:])
            return res[0] if self._one_output else res[:-1]
        # without the C caller, or a batch, or input the checks will name: Python
        flats = []
        for i, x in enumerate(args):
            a = x if type(x) is np.ndarray and x.dtype == np.float64 else self._array(x, i)
            if a.shape not in self._single[i]:
                return self._batch(args)
            flats.append(a)
        outs = self._call1(flats)
        if outs[-1][0] != 0:  # the status (NaN counts as nonzero)
            self._diagnose([(a, None) for a in flats], (), [0], outs[-1])
        if self._one_output:
            tail = self._tails[0]
            return float(outs[0][0]) if tail is None else outs[0].reshape(tail).copy()
        return tuple(float(o[0]) if tail is None else o.reshape(tail).copy()
                     for o, tail in zip(outs, self._tails, strict=False))

    def _batch(self, args):
        """A call with leading batch dimensions (see the module docstring)."""
        items = [self._split(a, i) for i, a in enumerate(args)]
        leads = [lead for _, lead in items if lead is not None]
        items = [(a.reshape(-1, size), lead) for (a, lead), size in zip(items, self.sizes,
                                                                        strict=True)]
        shape = np.broadcast_shapes(*leads)
        n = math.prod(shape)
        inputs, strides = [], []
        for (flat, lead), size in zip(items, self.sizes, strict=True):
            if lead is None or math.prod(lead) == 1:
                inputs.append(flat)
                strides.append(0)
            elif lead == shape:
                inputs.append(flat)
                strides.append(size)
            else:  # a broadcast that is not one against many: spelled out
                full = np.broadcast_to(flat.reshape(*lead, size), (*shape, size))
                inputs.append(np.ascontiguousarray(full).reshape(n, size))
                strides.append(size)
        *outs, status = self.backend().evaluate(n, inputs, strides)
        if status.any():  # NaN counts as nonzero
            self._diagnose(items, shape, np.flatnonzero(status), status.ravel())
        return self._shaped(outs, shape)

    def _split(self, x, i: int):
        """(float64 array, leading shape or None for a single value) of argument i, C-contiguous
        for a batch; ValueError for a shape that is neither."""
        a = x if type(x) is np.ndarray and x.dtype == np.float64 else self._array(x, i)
        s = a.shape
        if s in self._single[i]:
            return a, None
        r, c = self.shapes[i]
        if c == 1 and r == 1:
            return np.ascontiguousarray(a), s
        tail = (r,) if c == 1 else (r, c)
        if a.ndim > len(tail) and s[-len(tail):] == tail:
            return np.ascontiguousarray(a), s[:-len(tail)]

        what = spec(self.kinds[i])[1]
        raise ValueError(f"{self.names[i]}: expected {what} (or an array (..., "
                         f"{', '.join(map(str, tail))}) of them), got an array of shape {s}")

    def _array(self, x, i: int) -> np.ndarray:

        return as_floats(x, self.names[i], spec(self.kinds[i])[1])

    def _diagnose(self, items, shape, flagged, status):
        """Raise the error of the first flagged item that the Python checks reject (the checks
        of ``symse3._checks.check_numeric``, which name the argument and the reason), or of its
        result; items flagged only by a rounding difference at a tolerance pass."""

        for k in flagged:
            index = np.unravel_index(k, shape) if shape else ()
            for (flat, lead), kind, name, (r, c) in zip(items, self.kinds, self.names,
                                                        self.shapes, strict=True):
                if lead is None:
                    item, label = flat.reshape(-1), name
                else:
                    sub = tuple(i if d > 1 else 0 for i, d in zip(index[len(index) - len(lead):],
                                                                   lead, strict=True))
                    item = flat[np.ravel_multi_index(sub, lead) if lead else 0]
                    label = f"{name}[{', '.join(map(str, sub))}]" if sub else name
                check_numeric(item.reshape(r, c) if c > 1 else item.reshape(r), kind, label)
            where = f" at item {', '.join(map(str, index))} of the batch" if shape else ""
            if status[k] >= _SINGULAR:
                raise ValueError(f"{self.fname}: {self.singular[1]}{where}")
            if status[k] % _SINGULAR >= _BAD_RESULT or np.isnan(status[k]):
                raise ValueError(f"{self.builder.__name__}: the input is at a singularity of this "
                                 f"map (the result is not finite){where}")

    @functools.cached_property
    def _tails(self):
        """The numpy shape of each output of one item (None: a float)."""
        self.function  # noqa: B018 (sets out_shapes)
        return [None if (r, c) == (1, 1) else ((r,) if c == 1 else (r, c))
                for r, c in self.out_shapes]

    @functools.cached_property
    def _one_output(self) -> bool:
        return len(self._tails) == 1

    def _shaped(self, outs, shape):
        """numpy results: a float or (r,) or (r, c) for a single call, with ``shape`` in front
        for a batch."""
        res = []
        for o, (r, c) in zip(outs, self.out_shapes, strict=True):
            tail = () if (r, c) == (1, 1) else ((r,) if c == 1 else (r, c))
            if shape is None:
                res.append(float(o[0]) if not tail else o.reshape(tail))
            else:
                res.append(o.reshape(*shape, *tail))
        return res[0] if len(res) == 1 else tuple(res)


def _no_fast_path(*args):
    return None


@functools.cache
def batch_backend(function: ca.Function):
    """``function`` over batches: its generated-C loop (``symse3.codegen.batch``, cached on disk)
    or, without a C compiler, CasADi's virtual machine; either has ``evaluate(n, inputs,
    strides)`` and ``call1(inputs)`` (``symse3.codegen.cfunction.BatchFunction``). Built once."""
    return _compile(function)


def _compile(function: ca.Function):
    from symse3 import codegen

    try:
        return codegen.batch(function, f"symse3_{function.name()}")
    except codegen.CompilerNotFound as err:
        warnings.warn(f"symse3: {err}; numeric calls of {function.name()} run in CasADi's "
                      "virtual machine instead of generated C (10-100x slower)", NumericWarning,
                      stacklevel=4)
        return _VirtualMachine(function)


class _VirtualMachine:
    """The BatchFunction interface on CasADi's virtual machine: one map call per batch."""

    def __init__(self, function: ca.Function):
        self.function = function

    @functools.lru_cache(maxsize=32)  # noqa: B019 (one backend per dual function: bounded)
    def _mapped(self, n: int) -> ca.Function:
        return self.function.map(n) if n > 1 else self.function

    def call1(self, inputs):
        return [o.ravel() for o in self.evaluate(1, [np.reshape(x, (1, -1)) for x in inputs],
                                                 [0] * len(inputs))]

    def evaluate(self, n, inputs, strides):
        cols = [np.broadcast_to(x[:1], (n, x.shape[1])).T if s == 0 else x.T
                for x, s in zip(inputs, strides, strict=True)]
        res = self._mapped(n)(*cols)
        res = res if isinstance(res, (list, tuple)) else [res]
        return [np.array(r, dtype=float).reshape(-1, n).T for r in res]
