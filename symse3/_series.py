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
``sin(th/2)`` and ``cos(th/2)`` only, at angles where its cancellation error is below 1e-14. Those
two come from :func:`half_angle_sincos`, polynomials after a reduction by 2 pi, rather than from
the C library: the generated C then has no calls and no data-dependent jumps, which a batch of
random angles would mispredict. The closed form is fed a "safe" t (the switch value when the
series is taken), so that neither its value nor its forward or reverse derivatives can produce
inf or NaN. Values, first and second derivatives are then exact at theta = 0.
"""

from __future__ import annotations

import math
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


# 2 pi = _TWO_PI_HI + _TWO_PI_LO, the first with 30 significant bits so that k * _TWO_PI_HI is
# exact for |k| < 2^23 (Cody-Waite reduction; the sum misses 2 pi by 7e-26); pi/2 likewise
_TWO_PI_HI = 6.283185310661793
_TWO_PI_LO = -3.4822062782016664e-09
#: The largest rotation angle the reduction is exact for; beyond it the functions built on
#: :func:`half_angle_sincos` return NaN (and their numeric front doors raise ValueError).
MAX_ANGLE = 2.0**23 * _TWO_PI_HI
_HALF_PI_HI = 1.5707963267948966
_HALF_PI_LO = 6.123233995736766e-17
# Taylor coefficients of sin(z)/z in z^2; on |z| <= pi/2 the first omitted term is 1.2e-18
# (z^23/23!)
_SIN = [(-1) ** k / factorial(2 * k + 1) for k in range(11)]


def _sin(z):
    """sin(z) for |z| <= pi/2 within 2 ulp of the result (a polynomial: no call, no jump)."""
    return z * estrin(_SIN, z * z)


def half_angle_sincos(th):
    """``(sin(th/2), cos(th/2))`` up to a common sign, as polynomials: branch-free C.

    ``th`` is reduced to ``(-pi, pi]`` by a multiple of 2 pi, which flips both signs when the
    multiple is odd; every closed form below uses products or ratios of the two, which do not
    see the flip. For the half angle ``x`` in [-pi/2, pi/2], ``cos(x) = sin(pi/2 - |x|)`` (the
    subtraction exact near pi/2): both then come from the sine polynomial. For ``|th| <= pi``
    (no reduction) they are accurate relative to the result also where it is tiny (so that
    sin(th) at float pi is its true small value, not rounding noise); beyond, to a few ulp of 1
    for ``|th| <= MAX_ANGLE`` (5.3e7); beyond, NaN rather than a wrong rotation.
    """
    k = ca.ceil(th * (1 / (2 * math.pi)) - 0.5)  # 0 up to pi inclusive: no reduction there
    x = ca.if_else(ca.fabs(th) <= MAX_ANGLE, 0.5 * ((th - k * _TWO_PI_HI) - k * _TWO_PI_LO),
                   math.nan)
    return _sin(x), _sin((_HALF_PI_HI - ca.fabs(x)) + _HALF_PI_LO)


# atan(r)/r as a polynomial in r^2 on |r| <= tan(pi/8): mpmath.chebyfit at 50 digits, degree 11,
# approximation error 1.3e-18 (tests/test_accuracy.py checks the result against mpmath.atan)
_ATAN = [1.0, -0.3333333333333312, 0.19999999999940893, -0.14285714279250245,
         0.11111110744919658, -0.09090896809064027, 0.07692045330902225, -0.06662951813629191,
         0.05846878297330872, -0.05035102456601552, 0.03796525745386593, -0.017805397205419446]
_TAN_PI_8 = 0.41421356237309503


def step(x):
    """1 where ``x >= +0``, else 0 (``-0`` counts as negative), from the sign bit: unlike a
    comparison it never compiles to a jump, which random inputs would mispredict."""
    return 0.5 + 0.5 * ca.copysign(1, x)


def quadrant_angle(y, x):
    """``atan2(y, x)`` for ``x, y >= 0`` (not both 0), in [0, pi/2], as polynomials: branch-free C.

    The vector (x, y) is turned back by 0, pi/4 or pi/2 (chosen by sign bits, not comparisons)
    so that the remaining angle is within pi/8, whose tangent goes into a polynomial: within
    a few ulp relative to the result near 0 and absolutely elsewhere.
    """
    past_1 = step(y - _TAN_PI_8 * x)  # angle >= pi/8
    past_3 = step(_TAN_PI_8 * y - x)  # angle >= 3 pi/8
    middle = past_1 - past_3
    num = (1 - past_1) * y + middle * (y - x) - past_3 * x
    den = (1 - past_1) * x + middle * (y + x) + past_3 * y
    r = num / den
    return (past_1 + past_3) * (0.25 * math.pi) + r * estrin(_ATAN, r * r)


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


def estrin(coeffs, t):
    """The polynomial sum_k coeffs[k] t^k by Estrin's scheme: pairs ``c_k + c_(k+1) t``
    combined with t^2, t^4, ...; a dependency chain of log2(n) steps instead of Horner's n,
    which is what the generated C of a latency-bound map pays."""
    terms, power = list(coeffs), t
    while len(terms) > 1:
        terms = [terms[i] + power * terms[i + 1] if i + 1 < len(terms) else terms[i]
                 for i in range(0, len(terms), 2)]
        power = power * power
    return terms[0]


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
            trig[switch] = (small, (t_safe, th, inv_th, *half_angle_sincos(th)))
        small, args = trig[switch]
        out.append(ca.if_else(small, horner(coeffs, t), _closed(name, *args)))
    return tuple(out)
