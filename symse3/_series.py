"""Singularity-safe scalar coefficients of the SO(3)/SE(3) exponential, logarithm and Jacobians.

Each coefficient is a function of ``t = theta^2`` that is smooth at 0:

====  =========================================  ===============================
name  closed form                                used in
====  =========================================  ===============================
A     sin(th)/th                                 exp (Rodrigues)
B     (1 - cos th)/th^2                          exp, Jacobians
C     (th - sin th)/th^3                         J_l = V, Jacobians
D     1/th^2 - (1 + cos th)/(2 th sin th)        inverse Jacobians, log
E     (th^2 + 2 cos th - 2)/(2 th^4)             SE(3) Jacobian block Q
F     (2 th - 3 sin th + th cos th)/(2 th^5)     SE(3) Jacobian block Q
====  =========================================  ===============================

Below a per-coefficient switch the Taylor series in t is used (Horner form, enough terms that
the truncation is below 1e-17 at the switch); above it the closed form, written with
``sin(th/2)`` and ``cos(th/2)`` only (one sincos), at angles where its cancellation error is below
1e-14. The closed form is fed a "safe" t (the switch value when the series is taken), so that
neither its value nor its forward or reverse derivatives can produce inf or NaN. Values, first
and second derivatives are then exact at theta = 0.
"""

from __future__ import annotations

from fractions import Fraction
from math import factorial

import casadi as ca

# Bernoulli numbers B_2, B_4, ... (exact)
_BERNOULLI = [Fraction(1, 6), Fraction(-1, 30), Fraction(1, 42), Fraction(-1, 30),
              Fraction(5, 66), Fraction(-691, 2730), Fraction(7, 6), Fraction(-3617, 510),
              Fraction(43867, 798), Fraction(-174611, 330)]


def _alt(offset: int, terms: int):
    """Coefficients of sum_k (-1)^k t^k / (2k + offset)!."""
    return [(-1) ** k / factorial(2 * k + offset) for k in range(terms)]


# name -> (switch on t = theta^2, Taylor coefficients in t)
# (the first omitted term at the switch: A 2.5e-18, B 2.1e-19, C 1.6e-20, D 1.3e-23, E 9.5e-21,
# F 4.0e-21)
SERIES = {
    "A": (0.01, _alt(1, 5)),
    "B": (0.01, _alt(2, 5)),
    "C": (0.01, _alt(3, 5)),
    "D": (0.01, [float(-((-1) ** n) * _BERNOULLI[n - 1] / factorial(2 * n)) for n in range(1, 7)]),
    "E": (0.25, _alt(4, 7)),
    "F": (0.25, [(-1) ** k * (k + 1) / factorial(2 * k + 5) for k in range(7)]),
}


def _over(x, inv_th, n: int):
    """x / theta^n as n multiplications by 1/theta (CasADi would fold a product of 1/theta's
    back into a division, which costs several multiplications in C)."""
    for _ in range(n):
        x = x * inv_th
    return x


def _closed(name: str, t, th, inv_th, sh, ch):
    """Closed form at t = theta^2 > 0 from th = theta, inv_th = 1/theta, sh = sin(theta/2),
    ch = cos(theta/2)."""
    sin, one_minus_cos = 2 * sh * ch, 2 * sh * sh
    return {
        "A": lambda: _over(sin, inv_th, 1),
        "B": lambda: _over(one_minus_cos, inv_th, 2),
        "C": lambda: _over(th - sin, inv_th, 3),
        "D": lambda: _over(1 - th * ch / (2 * sh), inv_th, 2),
        "E": lambda: _over(0.5 * (t - 2 * one_minus_cos), inv_th, 4),
        "F": lambda: _over(0.5 * (3 * th - 3 * sin - th * one_minus_cos), inv_th, 5),
    }[name]()


def blend(cond, a, b):
    """``a`` where ``cond`` (a 0/1 comparison result) is 1, else ``b``, without a branch.

    ``cond * a + (1 - cond) * b`` is exact for finite ``a`` and ``b``; unlike ``if_else`` it
    compiles to arithmetic, not to a jump that random inputs mispredict. Only for branches
    whose values and derivatives are finite on the whole domain.
    """
    return cond * a + (1 - cond) * b


def horner(coeffs, t):
    acc = coeffs[-1]
    for c in reversed(coeffs[:-1]):
        acc = c + t * acc
    return acc


def coefficients(t, names: str):
    """The coefficients named by the letters of ``names`` at ``t = theta^2``, as a tuple.

    >>> import casadi as ca
    >>> [float(c) for c in coefficients(ca.DM(0.0), "ABCDEF")]  # doctest: +NORMALIZE_WHITESPACE
    [1.0, 0.5, 0.16666666666666666, 0.08333333333333333, 0.041666666666666664,
     0.008333333333333333]
    """
    out = []
    trig = {}
    for name in names:
        switch, coeffs = SERIES[name]
        if switch not in trig:  # one test, safe angle, sqrt, reciprocal and sincos per switch
            small = t < switch
            t_safe = ca.if_else(small, switch, t)
            # 1/theta as theta/t (CasADi would turn x * (1/theta) back into a division); it is
            # computed while sin and cos run
            th = ca.sqrt(t_safe)
            inv_th = th / t_safe
            half = 0.5 * th
            trig[switch] = (small, (t_safe, th, inv_th, ca.sin(half), ca.cos(half)))
        small, args = trig[switch]
        out.append(ca.if_else(small, horner(coeffs, t), _closed(name, *args)))
    return tuple(out)
