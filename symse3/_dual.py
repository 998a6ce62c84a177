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

from symse3._checks import SYMBOLIC, check_numeric, check_symbolic, spec
from symse3._numeric import FrontDoor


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
