"""Numbers in: the one conversion of user input to float64 arrays, with errors that name the
argument.

Every numeric front door (``symse3._dual``, ``symse3._numeric``, ``symse3.robot``) converts its
input here, so that text, complex numbers, objects and integers too large for a float are
refused the same way everywhere, never silently converted (numpy would drop an imaginary part
with only a ComplexWarning, and read ``"1"`` as 1.0).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

__all__ = ["as_floats", "all_finite", "first_nonfinite"]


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
