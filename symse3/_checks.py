"""Numbers in: the one conversion of user input to float64 arrays, and the checks of the
argument kinds (shape, finiteness, orthonormality), with errors that name the argument.

Every numeric front door (``symse3._dual``, ``symse3._numeric``, ``symse3.robot``) converts its
input here, so that text, complex numbers, objects and integers too large for a float are
refused the same way everywhere, never silently converted (numpy would drop an imaginary part
with only a ComplexWarning, and read ``"1"`` as 1.0).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from symse3._series import MAX_ANGLE

__all__ = ["as_floats", "all_finite", "first_nonfinite", "KINDS", "ORTHONORMAL_TOL", "spec",
           "is_symbolic", "check_symbolic", "check_numeric", "check_real", "check_rotation"]


def as_floats(x, name: str, what: str) -> np.ndarray:
    """``x`` as a float64 numpy array; ValueError naming ``name`` (and ``what`` was expected)
    for anything that is not real numbers.

    Examples
    --------
    >>> as_floats([1, 2.5], "q", "2 numbers")
    array([1. , 2.5])
    >>> as_floats([1j, 0], "q", "2 numbers")
    Traceback (most recent call last):
    ...
    ValueError: q: expected real numbers, got complex numbers
    """
    if type(x) is np.ndarray and x.dtype == np.float64:
        return x
    if isinstance(x, ca.DM):
        return x.full()
    if isinstance(x, str | bytes):
        raise ValueError(f"{name}: expected {what}, got the text {x!r}")
    try:
        raw = np.asarray(x)
    except (TypeError, ValueError, OverflowError) as err:
        raise ValueError(f"{name}: expected {what}, got {type(x).__name__}") from err
    kind = raw.dtype.kind
    if kind == "c":
        raise ValueError(f"{name}: expected real numbers, got complex numbers")
    if kind in "USV":
        raise ValueError(f"{name}: expected {what}, got text")
    try:
        return raw.astype(np.float64)
    except OverflowError:
        raise ValueError(f"{name}: a number is too large for a float (beyond 1.8e308)") from None
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name}: expected {what}, got {type(x).__name__}") from err


def all_finite(a: np.ndarray) -> bool:
    """Whether every entry is finite (entry by entry: a sum of finite numbers may overflow)."""
    return bool(np.isfinite(a).all())


def first_nonfinite(rows: np.ndarray) -> int:
    """The index of the first row (of a 2-D array) that has a non-finite entry."""
    return int(np.argwhere(~np.isfinite(rows).all(axis=1))[0, 0])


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
