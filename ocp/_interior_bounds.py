"""The inequality rows of the interior point (:mod:`symse3.ocp.interior`): their bounds, slacks
and bound duals, packed four rows per group (stage rows, terminal rows).

Between two iterations they are numpy arrays: the bounds ``(lo, hi, has lo, has hi)`` and the
duals ``(s_l, s_u, z_l, z_u)``, a missing bound with s = 1 and z = 0, and the warm start that
raises every complementarity product to mu. In the iteration a :class:`_Group` holds one group
as MX expressions: the residuals of the slack equations, ``Sigma`` and ``gamma`` of the
primal-dual reduction, the slack and dual steps; then the fraction-to-boundary step sizes and the
mean complementarity over the groups (every expression a masked product, never a branch).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

#: The packed duals, in their row order in ``Ds``, ``Dt`` (the bounds ``Bs``, ``Bt``: lo, hi,
#: has lo, has hi).
_DUALS = ("sl", "su", "zl", "zu")


def _bounds(lo, hi):
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    ml, mh = np.isfinite(lo), np.isfinite(hi)
    return np.where(ml, lo, 0.0), np.where(mh, hi, 0.0), ml, mh


def _pack_bounds(bounds):
    """``Bs`` (4 m_s, N) and ``Bt`` (4 m_t,): (lo, hi, has lo, has hi) row groups."""
    return tuple(np.concatenate([np.asarray(a, dtype=float) for a in bounds[k]], axis=0)
                 for k in ("s", "t"))


def _pack_duals(duals, Bs, Bt, m_s, m_t):
    """``Ds`` (4 m_s, N), ``Dt`` (4 m_t,) of (s_l, s_u, z_l, z_u); a missing bound gets s = 1,
    z = 0."""
    out = []
    for key, B, m in (("s", Bs, m_s), ("t", Bt, m_t)):
        mask = {"l": B[2 * m:3 * m] > 0, "u": B[3 * m:] > 0}
        rows = [np.where(mask[v[1]], duals[f"{v}_{key}"], 1.0 if v[0] == "s" else 0.0)
                for v in _DUALS]
        out.append(np.asfortranarray(np.concatenate(rows, axis=0)))
    return out[0], out[1]


def _unpack_duals(lam, nu, Ds, Dt, m_s, m_t) -> dict:
    out = {"lam": lam, "nu": np.asarray(nu).ravel()}
    for key, D, m in (("s", Ds, m_s), ("t", np.asarray(Dt).ravel(), m_t)):
        for i, v in enumerate(_DUALS):
            out[f"{v}_{key}"] = D[i * m:(i + 1) * m]
    return out


def _recentred(duals, bounds, mu):
    """Every complementarity product raised to at least mu: an active bound (z >= s) gets
    the slack mu / z, the others the slack max(s, sqrt(mu)) and the dual mu / s."""
    out = dict(duals)
    for key in ("s", "t"):
        for i, (sv, zv) in enumerate((("sl", "zl"), ("su", "zu"))):
            m = bounds[key][2 + i]
            s, z = duals[f"{sv}_{key}"], duals[f"{zv}_{key}"]
            low = m & (s * z < mu)
            active = low & (z >= s)
            rest = low & ~active
            s_new = np.where(active, mu / np.where(active, z, 1.0),
                             np.where(rest, np.maximum(s, np.sqrt(mu)), s))
            out[f"{sv}_{key}"] = s_new
            out[f"{zv}_{key}"] = np.where(rest, mu / s_new, z)
    return out


# ----------------------------------------------------------------------------- in the iteration


def _split(D, m: int):
    return [D[i * m:(i + 1) * m, :] for i in range(4)]


def _total(parts) -> ca.MX:
    """The sum of all entries of the matrices ``parts`` (zero for none)."""
    return sum((ca.sum1(ca.sum2(p)) for p in parts if p.numel()), ca.MX(0))


def _probe(parts) -> ca.MX:
    """A number that is finite if and only if every entry of ``parts`` is (their sum: CasADi
    folds ``0 * x`` and ``x - x`` to 0 when the graph is built, so no product with zero can
    carry a NaN; the step sizes, whose ``fmin`` would skip one, are among the parts)."""
    return _total(parts)


def _largest(parts) -> ca.MX:
    """The largest entry of the matrices ``parts`` (zero for none)."""
    return ca.mmax(ca.vertcat(*[ca.vec(p) for p in parts if p.numel()], ca.MX(0)))


class _Group:
    """One group of inequality rows (stage or terminal) in the iteration: its rows c, bounds,
    slacks and duals (module docstring), as MX expressions."""

    def __init__(self, c, D, B, m: int):
        self.c = c
        self.sl, self.su, self.zl, self.zu = _split(D, m)
        self.lo, self.hi, self.ml, self.mh = _split(B, m)
        self.rl = self.ml * (c - self.sl - self.lo)
        self.ru = self.mh * (c + self.su - self.hi)

    def complementarity(self):
        return [self.ml * self.sl * self.zl, self.mh * self.su * self.zu]

    def masks(self):
        return [self.ml, self.mh]

    def sigma(self):
        return self.ml * self.zl / self.sl + self.mh * self.zu / self.su

    def gamma(self, mu_l, mu_u):
        return self.mh * (mu_u / self.su + self.zu / self.su * self.ru) + \
            self.ml * (-mu_l / self.sl + self.zl / self.sl * self.rl)

    def steps(self, dc, mu_l, mu_u):
        """(ds_l, ds_u, dz_l, dz_u) from the change of the rows dc."""
        dsl, dsu = self.ml * (dc + self.rl), self.mh * (-dc - self.ru)
        return (dsl, dsu, self.ml * (mu_l / self.sl - self.zl - self.zl / self.sl * dsl),
                self.mh * (mu_u / self.su - self.zu - self.zu / self.su * dsu))

    def values(self):
        return self.sl, self.su, self.zl, self.zu


def _fraction_to_boundary(values, steps, masks, tau):
    """The largest alpha in (0, 1] with v + alpha dv >= (1 - tau) v for every masked v."""
    ratios = []
    for v, dv, m in zip(values, steps, masks, strict=True):
        if v.numel():
            shrink = m * (dv < 0)
            ratios.append(ca.vec(shrink * (-tau * v / (shrink * dv + (1 - shrink))) + (1 - shrink)))
    return ca.fmin(1, ca.mmin(ca.vertcat(*ratios))) if ratios else ca.MX(1)


def _step_sizes(groups, steps, tau):
    """Fraction-to-boundary step sizes of the slacks and of the bound duals."""
    out = []
    for which in ((0, 1), (2, 3)):
        values = [g.values()[i] for g in groups for i in which]
        deltas = [s[i] for s in steps for i in which]
        masks = [g.masks()[i % 2] for g in groups for i in which]
        out.append(_fraction_to_boundary(values, deltas, masks, tau))
    return out


def _mean(groups, values=None):
    """The mean complementarity of the bounded pairs (of ``values``: per group (s_l, s_u, z_l,
    z_u), default the current ones)."""
    count = _total([m for g in groups for m in g.masks()])
    total = 0
    for g, v in zip(groups, values or [g.values() for g in groups], strict=True):
        total += _total([g.ml * v[0] * v[2], g.mh * v[1] * v[3]])
    return total / ca.fmax(count, 1)


def _moved(groups, steps, ap, ad):
    """Per group (s_l, s_u, z_l, z_u) after the steps: slacks by ap, duals by ad."""
    return [[v + (ap if i < 2 else ad) * s for i, (v, s) in
             enumerate(zip(g.values(), st, strict=True))]
            for g, st in zip(groups, steps, strict=True)]
