"""The :class:`Metric` class: a constant left-invariant metric on SE(3) (eq. 4) and its
methods, checked on construction; the expressions are in ``symse3.metric._expr``, the
geodesics in ``symse3.metric._geodesic``, the factories of eqs. 5-6 and of a rigid body in
:mod:`symse3.metric`.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from symse3._checks import check_numeric, is_symbolic, spec
from symse3.metric import _geodesic
from symse3.metric._expr import (
    _DUALS,
    _KINDS,
    SYMMETRY_TOL,
    _euler_poincare,
    _structure_of,
    structure_constants,
)

#: Smallest admissible ratio of the smallest to the largest singular value of M.
DEGENERACY_TOL = 1e-12


class Metric:
    """Constant left-invariant metric ``<X, Y> = X^T M Y`` on se(3) (eq. 4).

    ``M`` is any symmetric nondegenerate 6x6 matrix, positive definite (a Riemannian metric, e.g.
    M_dg of eq. 6 or a rigid body's spatial inertia) or not (e.g. M_Ad of eq. 5). Attributes:
    ``M``, ``Minv``, ``is_positive_definite`` and ``structure`` ('double_geodesic',
    'ad_invariant' or None), which selects the closed-form geodesics.

    Parameters
    ----------
    M : (6, 6) array_like
        Symmetric, nondegenerate (smallest singular value at least 1e-12 of the largest).

    Raises
    ------
    ValueError
        M not a finite 6x6 matrix, not symmetric (within 1e-12 relative) or degenerate.

    Examples
    --------
    >>> from symse3.metric import double_geodesic
    >>> g = double_geodesic(2.0, 1.0)
    >>> g.inner([1, 0, 0, 0, 0, 0], [1, 0, 0, 1, 0, 0]), g.structure
    (2.0, 'double_geodesic')
    >>> Metric(np.zeros((6, 6)))
    Traceback (most recent call last):
    ...
    ValueError: M: a metric must be nondegenerate; the singular values of M range from 0 to 0
    """

    def __init__(self, M):
        M = check_numeric(M, "mat6", "M")
        scale = np.max(np.abs(M))
        if np.max(np.abs(M - M.T)) > SYMMETRY_TOL * scale:
            raise ValueError(f"M: a metric must be symmetric, got |M - M^T| = "
                             f"{np.max(np.abs(M - M.T)):.3g}")
        sv = np.linalg.svd(M, compute_uv=False)
        if scale == 0 or sv[-1] < DEGENERACY_TOL * sv[0]:
            raise ValueError(f"M: a metric must be nondegenerate; the singular values of M range "
                             f"from {sv[-1]:.3g} to {sv[0]:.3g}")
        self.M = 0.5 * (M + M.T)
        self.Minv = np.linalg.inv(self.M)
        self.Minv = 0.5 * (self.Minv + self.Minv.T)
        eig = np.linalg.eigvalsh(self.M)
        self.is_positive_definite = bool(eig[0] > 0)
        self.structure = _structure_of(self.M)
        self._functions: dict[str, ca.Function] = {}
        self._geodesics = _geodesic.GeodesicSolver(self, _euler_poincare)

    def __repr__(self):
        return f"Metric(structure={self.structure!r}, M=\n{self.M!r})"

    def function(self, name: str) -> ca.Function:
        """The casadi.Function of a method (``"connection"``, ``"curvature"``,
        ``"euler_poincare"``, ...) with this M folded in, built once, for derivatives, ``map``
        or code generation: ``metric_<name>(*arguments of the method)``.

        Parameters
        ----------
        name : str
            One of ``"inner"``, ``"energy"``, ``"connection"``, ``"euler_poincare"``,
            ``"covariant_acceleration"``, ``"covariant_derivative"``, ``"curvature"``,
            ``"momentum"``.

        Returns
        -------
        casadi.Function
            Inputs as the method's arguments (6x1 twists, 4x4 poses), dense outputs.

        Raises
        ------
        ValueError
            An unknown name.

        Examples
        --------
        >>> from symse3.metric import double_geodesic
        >>> f = double_geodesic().function("connection")
        >>> f.size_in(0), f.size_out(0)
        ((6, 1), (6, 1))
        """
        f = self._functions.get(name)
        if f is None:
            if name not in _KINDS:
                raise ValueError(f"unknown function {name!r}; available: {', '.join(_KINDS)}")
            kinds = _KINDS[name][2:]
            builder = _DUALS[name].builder
            syms = [ca.SX.sym(f"a{i}", *spec(k)[0]) for i, k in enumerate(kinds)]
            f = self._functions[name] = ca.Function(
                f"metric_{name}", syms, [builder(ca.DM(self.M), ca.DM(self.Minv), *syms)])
        return f

    def _call(self, name: str, *args):
        return _DUALS[name](self.M, self.Minv, *args)

    # -- public API ---------------------------------------------------------------------------

    def inner(self, X, Y):
        """``<X, Y> = X^T M Y`` (eq. 4).

        Parameters
        ----------
        X, Y : (6,) array_like or casadi.SX/MX
            Twists (omega, v).

        Returns
        -------
        float or casadi expression

        Raises
        ------
        ValueError
            Numeric input that is not a finite 6-vector.

        Examples
        --------
        >>> from symse3.metric import double_geodesic
        >>> double_geodesic(2.0, 1.0).inner([1, 0, 0, 0, 0, 0], [1, 0, 0, 1, 0, 0])
        2.0
        """
        return self._call("inner", X, Y)

    def energy(self, X):
        """Kinetic energy ``1/2 X^T M X`` of the body twist X (eq. 4).

        Parameters
        ----------
        X : (6,) array_like or casadi.SX/MX
            body twist (omega, v) (rad/s, m/s).

        Returns
        -------
        float or casadi expression
            ``1/2 X^T M X`` (J for an inertia M).

        Raises
        ------
        ValueError
            Numeric input that is not a finite 6-vector.

        Examples
        --------
        >>> from symse3.metric import double_geodesic
        >>> double_geodesic(2.0, 1.0).energy([1, 0, 0, 0, 0, 3])
        5.5
        """
        return self._call("energy", X)

    def connection(self, X, Y):
        """Levi-Civita connection ``nabla_X Y`` on left-invariant fields (Prop. 1, eq. 10):
        ``1/2 ([X, Y] - M^-1 (coad(X) M Y + coad(Y) M X))``, for any constant M.

        Parameters
        ----------
        X, Y : (6,) array_like or casadi.SX/MX
            Left-invariant fields, as twists (omega, v).

        Returns
        -------
        (6,) ndarray or (6, 1) casadi expression
            ``nabla_X Y`` in (omega, v) order.

        Raises
        ------
        ValueError
            Numeric input that is not a finite 6-vector.

        Examples
        --------
        >>> from symse3.metric import double_geodesic
        >>> double_geodesic().connection([0, 0, 1, 0, 0, 0], [0, 0, 0, 1, 0, 0])
        array([0., 0., 0., 0., 1., 0.])
        """
        return self._call("connection", X, Y)

    def christoffel(self) -> np.ndarray:
        """``G[i, j, k] = Gamma_ij^k`` with ``nabla_{A_i} A_j = Gamma_ij^k A_k`` (eq. 8), from
        the formula after eq. 8:
        ``Gamma_ij^k = 1/2 M^kl (c_lj^m M_mi + c_li^m M_mj + c_ij^m M_ml)``.

        Returns
        -------
        (6, 6, 6) ndarray
            ``G[i, j, k]``, indices in (omega, v) order.

        Examples
        --------
        >>> from symse3.metric import double_geodesic
        >>> G, m = double_geodesic().christoffel(), double_geodesic()
        >>> e = np.eye(6)
        >>> bool(np.allclose(G[2, 3], m.connection(e[2], e[3])))
        True
        """
        c, M = structure_constants(), self.M
        inner = (np.einsum("ljm,mi->ijl", c, M) + np.einsum("lim,mj->ijl", c, M)
                 + np.einsum("ijm,ml->ijl", c, M))
        return 0.5 * np.einsum("kl,ijl->ijk", self.Minv, inner)

    def euler_poincare(self, X, f=None):
        """``Xdot`` from the Euler-Poincare equations ``M Xdot = coad(X) M X + f`` (Prop. 2), f a
        body wrench (torque, force); f = None means f = 0 (geodesics).

        Parameters
        ----------
        X : (6,) array_like or casadi.SX/MX
            body twist (omega, v) (rad/s, m/s).
        f : (6,) array_like or casadi.SX/MX, optional
            Body wrench (torque, force); None for 0.

        Returns
        -------
        (6,) ndarray or (6, 1) casadi expression
            ``Xdot = M^-1 (coad(X) M X + f)``.

        Raises
        ------
        ValueError
            Numeric input that is not a finite 6-vector.

        Examples
        --------
        >>> from symse3.metric import ad_invariant
        >>> ad_invariant().euler_poincare([1, 2, 3, 4, 5, 6])   # screw motions: Xdot = 0
        array([0., 0., 0., 0., 0., 0.])
        """
        if f is None:
            f = ca.DM.zeros(6) if is_symbolic(X) else np.zeros(6)
        return self._call("euler_poincare", X, f)

    def covariant_acceleration(self, X, Xdot):
        """``Xdot + nabla_X X``: the body representative of ``nabla_gdot gdot`` along a curve with
        body twist X(t) (Appendix, eq. A2); zero exactly on geodesics.

        Parameters
        ----------
        X, Xdot : (6,) array_like or casadi.SX/MX
            Body twist (omega, v) and its time derivative.

        Returns
        -------
        (6,) ndarray or (6, 1) casadi expression

        Raises
        ------
        ValueError
            Numeric input that is not a finite 6-vector.

        Examples
        --------
        >>> from symse3.metric import double_geodesic
        >>> m = double_geodesic()
        >>> X = np.array([0.1, 0.2, 0.3, 1.0, 0.0, 0.0])
        >>> bool(np.allclose(m.covariant_acceleration(X, m.euler_poincare(X)), 0.0))
        True
        """
        return self._call("covariant_acceleration", X, Xdot)

    def covariant_derivative(self, X, Y, Ydot):
        """``Ydot + nabla_X Y``: the body representative of ``nabla_gdot (g Y(t))`` along a curve g
        with body twist X (eq. 8 with time-dependent coefficients, as in the proof of Prop. 2).

        Parameters
        ----------
        X : (6,) array_like or casadi.SX/MX
            Body twist (omega, v) of the curve.
        Y, Ydot : (6,) array_like or casadi.SX/MX
            The field along the curve (body coordinates) and its time derivative.

        Returns
        -------
        (6,) ndarray or (6, 1) casadi expression

        Raises
        ------
        ValueError
            Numeric input that is not a finite 6-vector.

        Examples
        --------
        >>> from symse3.metric import double_geodesic
        >>> m, X = double_geodesic(), np.array([0.1, 0.2, 0.3, 1.0, 0.0, 0.0])
        >>> bool(np.allclose(m.covariant_derivative(X, X, np.zeros(6)), m.connection(X, X)))
        True
        """
        return self._call("covariant_derivative", X, Y, Ydot)

    def curvature(self, X, Y, Z):
        """Riemann curvature ``R(X, Y) Z = nabla_X nabla_Y Z - nabla_Y nabla_X Z - nabla_[X,Y] Z``
        of left-invariant fields (the R of Theorem 1). With this sign the sectional curvature is
        ``K(X, Y) = <R(X, Y) Y, X> / (<X, X><Y, Y> - <X, Y>^2)`` (see :meth:`sectional_curvature`).

        Parameters
        ----------
        X, Y, Z : (6,) array_like or casadi.SX/MX
            Twists (omega, v).

        Returns
        -------
        (6,) ndarray or (6, 1) casadi expression

        Raises
        ------
        ValueError
            Numeric input that is not a finite 6-vector.

        Examples
        --------
        >>> from symse3.metric import double_geodesic
        >>> e = np.eye(6)
        >>> double_geodesic().curvature(e[3], e[4], e[4])    # translations are flat
        array([0., 0., 0., 0., 0., 0.])
        """
        return self._call("curvature", X, Y, Z)

    def sectional_curvature(self, X, Y):
        """``K(X, Y) = <R(X, Y) Y, X> / (<X, X> <Y, Y> - <X, Y>^2)`` of the plane span(X, Y).

        Parameters
        ----------
        X, Y : (6,) array_like or casadi.SX/MX
            Twists (omega, v) spanning the plane.

        Returns
        -------
        float or casadi expression

        Raises
        ------
        ValueError
            Numeric X, Y that are not finite 6-vectors or span a degenerate plane.

        Examples
        --------
        >>> from symse3.metric import double_geodesic
        >>> e = np.eye(6)
        >>> round(double_geodesic().sectional_curvature(e[0], e[1]), 12)   # SO(3): K = 1/4
        0.25
        """
        num = self.inner(self.curvature(X, Y, Y), X)
        den = self.inner(X, X) * self.inner(Y, Y) - self.inner(X, Y) ** 2
        if not is_symbolic(num) and abs(den) <= 1e-14 * (abs(self.inner(X, X) * self.inner(Y, Y))):
            raise ValueError("sectional_curvature: X and Y span a degenerate plane")
        return num / den

    def momentum(self, g, X):
        """Spatial momentum ``Ad_g^-T M X = Ad*_{g^-1} (M X)`` (eq. 11): constant along geodesics
        (Noether's theorem for the left-invariant metric), ``d/dt = Ad_g^-T f`` in general.

        Parameters
        ----------
        g : (4, 4) array_like or casadi.SX/MX
            Pose.
        X : (6,) array_like or casadi.SX/MX
            body twist (omega, v) (rad/s, m/s).

        Returns
        -------
        (6,) ndarray or (6, 1) casadi expression
            Spatial momentum (angular, linear).

        Raises
        ------
        ValueError
            Numeric g that is not a pose, or X that is not a finite 6-vector.

        Examples
        --------
        >>> from symse3.metric import rigid_body
        >>> m = rigid_body(2.0, [0.1, 0.2, 0.3], [0.0, 0.0, 0.1])
        >>> X0 = np.array([1.0, 0.5, 0.0, 0.0, 0.0, 1.0])
        >>> a = m.momentum(m.geodesic(np.eye(4), X0, 0.0), X0)
        >>> b = m.momentum(m.geodesic(np.eye(4), X0, 0.5), m.geodesic_twist(X0, 0.5))
        >>> bool(np.allclose(a, b, atol=1e-9))
        True
        """
        return self._call("momentum", g, X)

    # -- geodesics ----------------------------------------------------------------------------

    def geodesic(self, g0, X0, t, *, method="auto", steps=None, tol=1e-11):
        """The geodesic through g0 with body twist X0 at t = 0 (Prop. 2 with f = 0), at time t.

        ``t`` a float (returns a 4x4 pose) or an array of n times (returns (n, 4, 4)).

        * M_dg (eq. 6): ``(R0 exp(t omega0^), p0 + t R0 v0)``, the rotation geodesic and the
          straight line with constant spatial velocity ``R0 v0`` (whatever alpha, beta).
        * M_Ad (eq. 5): the screw motion ``g0 exp(t X0)``.
        * any other M, or ``method="rkmk4"``: the order-4 Runge-Kutta-Munthe-Kaas integrator
          (``symse3.metric._geodesic.rkmk4_step``) with ``g_{k+1} = g_k exp(u_k)``. With
          ``steps=None`` the step count is doubled until two solutions differ by less than
          ``15 tol`` (so the estimated error of the returned one is below ``tol``);
          ``steps=N`` uses N steps over ``[0, max |t|]``. For symbolic input ``steps``
          defaults to 128 (fixed).

        Parameters
        ----------
        g0 : (4, 4) array_like or casadi.SX/MX
            Initial pose.
        X0 : (6,) array_like or casadi.SX/MX
            Initial body twist (omega, v) (rad/s, m/s).
        t : float, (n,) array_like or casadi scalar
            Time(s), of any sign (s).
        method : {"auto", "rkmk4"}
            ``"auto"``: closed forms for M_dg and M_Ad, RKMK4 otherwise.
        steps : int, optional
            Fixed number of RKMK4 steps (default: adaptive to ``tol``; 128 for symbols).
        tol : float
            Target error of the adaptive RKMK4.

        Returns
        -------
        (4, 4) or (n, 4, 4) ndarray, or (4, 4) casadi expression
            The pose(s) at t.

        Raises
        ------
        ValueError
            Invalid g0, X0, t, method or steps, a non-finite solution, or an adaptive
            integration that does not reach ``tol``.

        Examples
        --------
        >>> from symse3.metric import double_geodesic
        >>> m = double_geodesic()
        >>> m.geodesic(np.eye(4), [0, 0, 1.0, 1.0, 0, 0], [0.0, 1.0])[:, :3, 3]   # a straight line
        array([[0., 0., 0.],
               [1., 0., 0.]])
        """
        return self._geodesics.solve(g0, X0, t, method, steps, tol)[0]

    def geodesic_twist(self, X0, t, *, method="auto", steps=None, tol=1e-11):
        """The body twist ``g^-1 gdot`` along :meth:`geodesic` (independent of g0): X0 for M_Ad,
        ``(omega0, exp(-t omega0^) v0)`` for M_dg (the body velocity turns so that the spatial
        velocity ``R v`` stays ``R0 v0``), the Euler-Poincare solution otherwise.
        Returns (6,) for a float t, (n, 6) for n times.

        Parameters
        ----------
        X0 : (6,) array_like or casadi.SX/MX
            Initial body twist (omega, v) (rad/s, m/s).
        t, method, steps, tol
            As :meth:`geodesic`.

        Returns
        -------
        (6,) or (n, 6) ndarray, or (6, 1) casadi expression
            Body twists (omega, v) at t.

        Raises
        ------
        ValueError
            As :meth:`geodesic`.

        Examples
        --------
        >>> from symse3.metric import ad_invariant
        >>> ad_invariant().geodesic_twist([0, 0, 1.0, 1.0, 0, 0], 2.0)   # screw motions: constant
        array([0., 0., 1., 1., 0., 0.])
        """
        return self._geodesics.solve(np.eye(4) if not is_symbolic(X0, t) else ca.DM.eye(4), X0,
                                     t, method, steps, tol)[1]
