"""One expression, two front doors: CasADi symbols in, expression out; numbers in, numpy out.

Every geometric function of symse3 is written once, as a builder of CasADi expressions. The
decorator :func:`dual` turns such a builder into a public function that

* returns the expression when any argument is an ``SX`` or ``MX`` symbol or expression, and
* otherwise checks the numeric arguments (shape, finiteness, orthonormality; leading batch
  dimensions allowed), evaluates generated C built once from the same builder
  (``symse3._numeric``), and returns float64 numpy arrays.

So numeric values, derivatives and generated C all come from one expression.
"""

from __future__ import annotations

import functools
import inspect

import casadi as ca
import numpy as np

from symse3._checks import all_finite, as_floats
from symse3._numeric import FrontDoor
from symse3._series import MAX_ANGLE

#: Tolerance on ``R^T R = I`` and ``det R = 1`` for numeric rotations.
ORTHONORMAL_TOL = 1e-9

SYMBOLIC = (ca.SX, ca.MX)
_EYE3 = np.eye(3)

# Argument kinds: name -> (shape, description)
KINDS = {
    "scalar": ((1, 1), "a finite float"),
    "vec3": ((3, 1), "a 3-vector"),
    "vec6": ((6, 1), "a twist (omega, v) of shape (6,)"),
    # as vec3 / vec6, for the exponentials and Jacobians: |omega| <= MAX_ANGLE
    "rotvec": ((3, 1), "a 3-vector"),
    "twist": ((6, 1), "a twist (omega, v) of shape (6,)"),
    "mat3": ((3, 3), "a 3x3 matrix"),
    "mat6": ((6, 6), "a 6x6 matrix"),
    "rot": ((3, 3), "a 3x3 rotation matrix"),
    "pose": ((4, 4), "a 4x4 homogeneous pose [[R, p], [0, 1]]"),
    "se3mat": ((4, 4), "a 4x4 se(3) matrix [[omega^, v], [0, 0]]"),
}


def spec(kind: str):
    """Shape and description of an argument kind: a name of ``KINDS``, ``"vec:n"`` (an
    n-vector) or ``"mat:rxc"`` (an r x c matrix)."""
    if kind in KINDS:
        return KINDS[kind]
    if kind.startswith("vec:"):
        n = int(kind[4:])
        return (n, 1), f"a {n}-vector"
    if kind.startswith("mat:"):
        r, c = (int(v) for v in kind[4:].split("x"))
        return (r, c), f"a {r}x{c} matrix"
    raise KeyError(f"unknown argument kind {kind!r}")


def is_symbolic(*args) -> bool:
    """True if any argument is a CasADi SX or MX expression."""
    return any(isinstance(a, SYMBOLIC) for a in args)


def check_symbolic(x, kind: str, name: str):
    """Check the shape of a symbolic argument; a row vector is accepted as a column."""
    shape, what = spec(kind)
    if shape[1] == 1 and x.shape == (1, shape[0]):
        x = x.T
    if x.shape != shape:
        raise ValueError(f"{name}: expected {what}, got a CasADi expression of shape {x.shape}")
    return x


def check_numeric(x, kind: str, name: str) -> np.ndarray:
    """Check a numeric argument and return it as a float64 array of the kind's shape.

    One value, not a batch: vectors are accepted with shape (n,), (n, 1) or (1, n); matrices
    with their exact shape (the batched front doors of ``symse3._numeric`` read (1, n) as a
    batch of one). Rotations (and the rotation block of poses) must be orthonormal with det +1
    within ``ORTHONORMAL_TOL``: use ``so3.project`` / ``se3.project`` for drifted matrices.
    Text, complex numbers and integers too large for a float are refused
    (``symse3._checks.as_floats``).
    """
    shape, what = spec(kind)
    a = as_floats(x, name, what)
    if shape == (1, 1):
        if a.size != 1:
            raise ValueError(f"{name}: expected {what}, got an array of shape {a.shape}")
        a = a.reshape(1, 1)
    elif shape[1] == 1:
        if a.shape not in ((shape[0],), (shape[0], 1), (1, shape[0])):
            raise ValueError(f"{name}: expected {what}, got an array of shape {a.shape}")
        a = a.reshape(shape)
    elif a.shape != shape:
        raise ValueError(f"{name}: expected {what}, got an array of shape {a.shape}")
    if not all_finite(a):
        raise ValueError(f"{name}: expected finite numbers, got {a.tolist()}")
    if kind in ("rotvec", "twist") and np.linalg.norm(a[:3]) > MAX_ANGLE:
        raise ValueError(f"{name}: rotation angle {np.linalg.norm(a[:3]):.3g} rad is beyond "
                         f"{MAX_ANGLE:.3g}, where exp and its Jacobians lose the angle modulo "
                         "2 pi; reduce it first")
    if kind == "rot":
        check_rotation(a, name)
    elif kind == "pose":
        if np.max(np.abs(a[3] - [0.0, 0.0, 0.0, 1.0])) > ORTHONORMAL_TOL:
            raise ValueError(f"{name}: the last row of a pose must be [0, 0, 0, 1], got {a[3]}")
        check_rotation(a[:3, :3], name + " (rotation block)")
    elif kind == "se3mat":
        if np.max(np.abs(a[3])) > ORTHONORMAL_TOL:
            raise ValueError(f"{name}: the last row of an se(3) matrix must be 0, got {a[3]}")
        if np.max(np.abs(a[:3, :3] + a[:3, :3].T)) > ORTHONORMAL_TOL:
            raise ValueError(f"{name}: the 3x3 block of an se(3) matrix must be skew-symmetric")
    return a


def check_real(x, name: str) -> float:
    """A finite float, or ValueError naming the argument (text such as ``"1"`` included)."""
    a = as_floats(x, name, "a number")
    if a.size != 1:
        raise ValueError(f"{name}: expected a number, got an array of shape {a.shape}")
    v = float(a.reshape(()))
    if not np.isfinite(v):
        raise ValueError(f"{name}: expected a finite number, got {v}")
    return v


def check_rotation(R: np.ndarray, name: str) -> None:
    """Raise ValueError unless R is orthonormal with det +1 within ORTHONORMAL_TOL."""
    err = float(np.abs(R.T @ R - _EYE3).max())
    r = R.ravel().tolist()  # the determinant in plain floats: cheaper than np.linalg.det
    det = (r[0] * (r[4] * r[8] - r[5] * r[7]) - r[1] * (r[3] * r[8] - r[5] * r[6])
           + r[2] * (r[3] * r[7] - r[4] * r[6]))
    if err > ORTHONORMAL_TOL or abs(det - 1.0) > ORTHONORMAL_TOL:
        raise ValueError(
            f"{name}: expected a rotation matrix (R^T R = I and det R = +1 within "
            f"{ORTHONORMAL_TOL:g}); got |R^T R - I| = {err:.3g}, det R = {det:.12g}. "
            "Use symse3.so3.project / symse3.se3.project to re-orthonormalise a drifted matrix."
        )


def to_numpy(value):
    """A CasADi DM result as numpy: column vectors flattened, 1x1 as float."""
    a = np.array(value, dtype=float)
    if a.shape == (1, 1):
        return float(a[0, 0])
    if a.ndim == 2 and a.shape[1] == 1:
        return a[:, 0]
    return a


def dual(*kinds: str, name: str | None = None, singular=None):
    """Decorator: make an expression builder usable with CasADi symbols and with numbers.

    ``kinds`` names the kind of each positional argument (see :func:`spec`). The builder is called
    with CasADi expressions only. Numeric calls go through a :class:`symse3._numeric.FrontDoor`:
    arguments may carry leading batch dimensions (broadcast against each other), and the whole
    batch is one call of generated C built from the same builder (CasADi's virtual machine where
    there is no C compiler). Inputs are checked as by :func:`check_numeric`; a non-finite output
    means the input is at a singularity of the formula, and ``singular = (predicate, reason)``
    declares one where the formula stays finite but meaningless (ValueError with ``reason``).
    ``public.function()`` is the plain ``casadi.Function`` of the builder (column-major), for
    derivatives, ``map`` and code generation.
    """

    def wrap(builder):
        names = list(inspect.signature(builder).parameters)[: len(kinds)]
        fname = name or f"{builder.__module__.rsplit('.', 1)[-1]}_{builder.__name__}"

        @functools.cache
        def compiled() -> ca.Function:
            syms = [ca.SX.sym(n, *spec(k)[0]) for n, k in zip(names, kinds, strict=True)]
            out = builder(*syms)
            outs = list(out) if isinstance(out, tuple) else [out]
            return ca.Function(fname, syms, [ca.densify(o) for o in outs], names,
                               [f"o{i}" for i in range(len(outs))])

        front_door = FrontDoor(builder, kinds, names, fname, singular)

        @functools.wraps(builder)
        def public(*args):
            if len(args) != len(kinds):
                raise TypeError(
                    f"{builder.__name__}() takes {len(kinds)} arguments, got {len(args)}")
            for a in args:  # a loop, not is_symbolic(*args): numeric calls are hot
                if isinstance(a, SYMBOLIC):
                    break
            else:
                return front_door(*args)
            checked = [
                check_symbolic(a, k, n) if isinstance(a, SYMBOLIC)
                else ca.DM(check_numeric(a, k, n))
                for a, k, n in zip(args, kinds, names, strict=True)
            ]
            return builder(*checked)

        public.function = compiled
        public.builder = builder
        public.front_door = front_door
        return public

    return wrap
