"""Re-solving the acceleration-cost spline (Section 3.1) in milliseconds: :class:`Planner`.

The NLP of :mod:`symse3.ocp.spline` written in stage form (:mod:`symse3.ocp._stages`): the state of
node k is ``x_k = (xi_k, X_k, A_k)`` (chart coordinates of the pose around the reference pose,
body twist, its derivative), the control of interval k is the next node's ``(X_{k+1},
A_{k+1})``, and the dynamics are the sixth-order Magnus step on the chart,

    xi_{k+1} = log(gref_{k+1}^-1 gref_k exp(xi_k) exp(Omega_k)),

with the cost of the interval by 3-point Gauss-Legendre quadrature: the same discretisation,
so the same optimum, as :func:`symse3.ocp.solve_spline` (its group defect is this equation solved
for the next node). The boundary conditions are ``xi_0 = 0``, ``X_0 = X0`` (fixed components of x_0)
and ``xi_N = 0``, ``X_N = Xf`` (terminal equality constraints).

Each Newton step (exact Hessian of the Lagrangian, the linear-quadratic subproblem solved by
the Riccati recursion of :mod:`symse3.ocp.riccati`) is ONE generated C function; a re-solve is
typically two or three of them, warm-started from the previous solution (its poses are the
new chart centres). Speed: ``bench/bench_ocp.py``, docs/ocp.md.
"""

from __future__ import annotations

import concurrent.futures
import functools
import threading
import time
import warnings

import casadi as ca
import numpy as np

from symse3 import codegen, se3
from symse3._checks import check_numeric, check_real
from symse3.ocp import _kernels, _stages, riccati, spline
from symse3.ocp.spline import SplineResult

__all__ = ["Planner"]

_NX, _NU, _NT, _NPS = 18, 12, 12, 13
#: A Newton step (a factorisation) costs about as much as this many chord steps (measured:
#: 6.4 ms against 0.88 ms at N = 64); chord steps predicted to need more than this to reach
#: the tolerance at their observed contraction are replaced by a refactorisation.
_CHORD_BUDGET = 8


def _interval(v, h, M: np.ndarray):
    """(cost, Magnus step Omega) of an interval of length h with node twists and accelerations
    v = (X_k, A_k, X_{k+1}, A_{k+1}), metric M (numbers: the generated code is specialised to
    it, a diagonal M_dg gives a third of the instructions of a general one)."""
    X0, A0, X1, A1 = ca.vertsplit(v, 6)
    M, Minv = ca.sparsify(ca.DM(M)), ca.sparsify(ca.DM(np.linalg.inv(M)))
    H, dH = spline._hermite(spline._C)
    Xg = [H[0, j] * X0 + H[1, j] * h * A0 + H[2, j] * X1 + H[3, j] * h * A1 for j in range(3)]
    Ag = [(dH[0, j] * X0 + dH[2, j] * X1) / h + dH[1, j] * A0 + dH[3, j] * A1 for j in range(3)]
    cost = 0
    for j in range(3):
        U = Ag[j] - Minv @ (se3.coad(Xg[j]) @ (M @ Xg[j]))      # Xdot + nabla_X X (Prop. 1)
        cost += h * spline._W[j] * (U.T @ M @ U)
    return cost, spline.magnus6(h, *Xg)


def _chart_step(xi, omega, D):
    """``log(D exp(xi) exp(Omega))``: the next node's chart coordinates."""
    return se3.log(se3.compose(spline._pose12(D), se3.compose(se3.exp(xi), se3.exp(omega))))


def _stage_function(M: np.ndarray) -> ca.Function:
    """``(x, u, p) -> (f, c, l)`` of one interval; p = (D (12), h)."""
    x, u, p = ca.SX.sym("x", _NX), ca.SX.sym("u", _NU), ca.SX.sym("p", _NPS)
    cost, omega = _interval(ca.vertcat(x[6:], u), p[12], M)
    return ca.Function("spline_stage", [x, u, p],
                       [ca.vertcat(_chart_step(x[:6], omega, p[:12]), u), ca.SX(0, 1), cost])


def _stage_hessian_function(M: np.ndarray) -> ca.Function:
    """The Hessian of ``sigma l + lam^T f`` by the chain rule through the Magnus step: the
    exp/log composition is differentiated twice in its 12 arguments (xi, Omega) only, the
    polynomial Omega(v) and the cost in v = (X_k, A_k, X_{k+1}, A_{k+1}); a third of the
    instructions of differentiating the composition in all 30 unknowns."""
    x, u, p = ca.SX.sym("x", _NX), ca.SX.sym("u", _NU), ca.SX.sym("p", _NPS)
    lf, lc, sigma = ca.SX.sym("lf", _NX), ca.SX.sym("lc", 0), ca.SX.sym("sigma")
    v = ca.vertcat(x[6:], u)
    cost, omega = _interval(v, p[12], M)
    xi_s, om_s, lam = ca.SX.sym("xi", 6), ca.SX.sym("om", 6), ca.SX.sym("lam", 6)
    z = ca.vertcat(xi_s, om_s)
    step = _chart_step(xi_s, om_s, p[:12])
    phi = ca.Function("phi", [xi_s, om_s, lam, p],
                      [ca.hessian(ca.dot(lam, step), z)[0], ca.jacobian(step, om_s)])
    Hphi, Jom = phi(x[:6], omega, lf[:6], p)
    Jm = ca.jacobian(omega, v)
    mu = ca.SX.sym("mu", 6)
    Hm = ca.Function("Hm", [v, mu, p], [ca.hessian(ca.dot(mu, omega), v)[0]])(v, Jom.T @ lf[:6], p)
    Hv = sigma * ca.hessian(cost, v)[0] + Jm.T @ Hphi[6:, 6:] @ Jm + Hm
    Hxv = Hphi[:6, 6:] @ Jm
    H = ca.blockcat([[Hphi[:6, :6], Hxv], [Hxv.T, Hv]])
    return ca.Function("spline_stage_hessian", [x, u, p, lf, lc, sigma], [H])


def _terminal_function() -> ca.Function:
    """``(x_N, (xi_goal, Xf)) -> (c, 0)``: the last node at the goal (its chart coordinates
    ``xi_goal = log(gref_N^-1 gf)``) with the twist Xf."""
    x, pt = ca.SX.sym("x", _NX), ca.SX.sym("pt", 12)
    return ca.Function("spline_terminal", [x, pt], [x[:12] - pt, ca.SX(0)])


def _library(N: int, M_bytes: bytes):
    """The functions of :func:`_graph` to call now, and None or the future of faster ones: the
    library generated for this N if it is in the cache (or built in this process), else the
    graph on the stage kernels (compiled once per metric, whatever N: a new N compiles
    nothing) while that library is built in a background thread; without quick builds
    (:func:`symse3.codegen.optimised`, for timed code) the library, built here."""
    key = (N, M_bytes)
    with _BUILDS_LOCK:
        future = _BUILDS.get(key)
        if future is None:
            functions = _graph(N, M_bytes)
            try:
                lib = codegen.cached(functions, f"spline_planner_{N}")
            except codegen.CompilerNotFound:
                lib = None
            if lib is None and codegen.quick_builds():
                future = _in_background(_compiled, functions, f"spline_planner_{N}")
            else:       # in the cache, or for timed code (no quick builds): built here
                future = concurrent.futures.Future()
                future.set_result(_calls(lib, functions) if lib is not None
                                  else _compiled(functions, f"spline_planner_{N}"))
            _BUILDS[key] = future
    if future.done():
        return future.result(), None
    return _on_kernels(N, M_bytes), future


_BUILDS: dict = {}
_BUILDS_LOCK = threading.Lock()


def _in_background(function, *args) -> concurrent.futures.Future:
    """``function(*args)`` in a daemon thread: a process that is done does not wait for the
    build at exit (the cache's entry lock and staged files survive an interrupted build)."""
    future = concurrent.futures.Future()

    def run():
        try:
            future.set_result(function(*args))
        except BaseException as err:  # noqa: BLE001 (delivered to the caller)
            future.set_exception(err)

    threading.Thread(target=run, name="symse3-planner-build", daemon=True).start()
    return future


@functools.cache
def _on_kernels(N: int, M_bytes: bytes) -> dict:
    """The functions of :func:`_graph` in CasADi's virtual machine on compiled stage kernels
    (about three times slower than the library generated for N); the factorisation stays
    casadi.DM between the calls (converting it would cost more than a chord step)."""
    newton, chord, evaluate = _kernels.build(lambda compiled: _graph(N, M_bytes),
                                             "spline_planner")
    return {"newton": _kernels.numpy_function(newton, range(4, newton.n_out())),
            "chord": _kernels.numpy_function(chord), "evaluate": _kernels.numpy_function(evaluate),
            "quick": None, "functions": [newton, chord, evaluate]}


def _graph(N: int, M_bytes: bytes) -> list[ca.Function]:
    """The Newton step (with its factorisation), the frozen-matrix (chord) step and the
    evaluation of the stage spline problem of N intervals."""
    M = np.frombuffer(M_bytes).reshape(6, 6)
    layout = _stages.Layout(N=N, nx=_NX, nu=_NU, ng=0, nt=_NT, nps=_NPS, npt=12)
    model = _stages.SXModel(_stage_function(M), _terminal_function(), layout,
                            stage_hessian=_stage_hessian_function(M))
    X, U = ca.MX.sym("X", _NX, N + 1), ca.MX.sym("U", _NU, N)
    P, pt = ca.MX.sym("P", _NPS, N), ca.MX.sym("pt", 12)
    lam, nu, rho = ca.MX.sym("lam", _NX, N), ca.MX.sym("nu", _NT), ca.MX.sym("rho")
    S, T = model.stage(X[:, :N], U, P), model.terminal(X[:, N], pt)
    gaps = S["f"] - X[:, 1:]
    free = np.r_[np.zeros(12), np.ones(6)]                    # A_0 is free
    F_sp = _stages.blocks(S["f_xu"], _NX + _NU, N)[1]          # skip the zeros of [A B]
    factor = riccati.factor_function(_NX, _NU, _NT, N, F_sp)
    F = ca.project(S["f_xu"], factor.sparsity_in(2))
    d = ca.densify
    H = model.stage_hessian(X[:, :N], U, P, lam, ca.MX(0, N), 1.0)
    HN = model.terminal_hessian(X[:, N], pt, nu, 1.0)
    common = [d(S["l_xu"]), F, gaps]
    terminal = [d(T["l_x"]), d(T["c_x"]), T["c"], free, rho]
    full = factor(d(H), *common, d(HN), *terminal)
    # the chord step: the matrices of an earlier point, the residuals of this one; the gradient
    # carries the change of the Jacobians times the multipliers (its fixed point is the KKT
    # point of the NLP)
    F_old = ca.MX.sym("F_old", _NX, (_NX + _NU) * N)
    factors = [ca.MX.sym(n, factor.sparsity_out(4 + i)) for i, n in enumerate(riccati.FACTORS)]
    F_old_sp = ca.project(F_old, factor.sparsity_in(2))
    change = _kernels.kernel(_adjoint(F_sp)).map(N)(F, F_old_sp, lam)
    resolve = riccati.resolve_function(_NX, _NU, _NT, N, F_sp)
    chord = resolve(d(S["l_xu"]) + change, F_old_sp, gaps, *terminal, *factors)
    cost = ca.sum2(S["l"]) + T["l"]
    infeasibility = ca.mmax(ca.fabs(ca.vertcat(ca.vec(gaps), T["c"])))
    args, names = [X, U, P, pt, lam, nu, rho], ["X", "U", "P", "pt", "lam", "nu", "rho"]
    steps = ["dx", "du", "lam_next", "nu_next"]
    functions = [
        ca.Function(f"spline_newton_{N}", args, [*full, d(F)], names,
                    [*steps, *riccati.FACTORS, "F"]),
        ca.Function(f"spline_chord_{N}", [*args, F_old, *factors], list(chord),
                    [*names, "F_old", *riccati.FACTORS], steps),
        ca.Function(f"spline_evaluate_{N}", [X, U, P, pt], [cost, infeasibility],
                    ["X", "U", "P", "pt"], ["cost", "infeasibility"])]
    return functions


def _compiled(functions: list[ca.Function], name: str) -> dict:
    """The functions as a quick build (seconds of gcc at -O0 for a new N instead of tens of
    seconds, the optimised build left to a background process: :func:`symse3.codegen.build`),
    called with numpy arrays; ``"quick"``: the library, to upgrade from once its optimised build
    has landed (None when it is optimised already, or without a C compiler: the VM)."""
    try:
        lib = codegen.build(functions, name, quick=True)
    except codegen.CompilerNotFound:
        calls = riccati.compiled(functions, name)
        return {**dict(zip(("newton", "chord", "evaluate"), calls, strict=True)),
                "quick": None, "functions": functions}
    return _calls(lib, functions)


def _calls(lib, functions) -> dict:
    calls = [codegen.CFunction(lib.library, f) for f in functions]
    return {**dict(zip(("newton", "chord", "evaluate"), calls, strict=True)),
            "quick": lib if lib.optimised is not None else None, "functions": functions}


def _slow_contraction(size: float, last: float, tol: float) -> bool:
    """Whether chord steps contracting at the rate ``size / last`` need more than
    :data:`_CHORD_BUDGET` more steps to reach ``tol``."""
    ratio = size / last
    return 0.0 < ratio < 1.0 and np.log(tol / size) / np.log(ratio) > _CHORD_BUDGET


def _adjoint(F_sp: ca.Sparsity) -> ca.Function:
    """``(F - F_old)^T lam`` of one stage, F and F_old (nx, nx + nu) with the sparsity of [A B]
    (the change of the Jacobian times the multipliers: SX, so only its nonzeros are touched)."""
    F, F_old, lam = ca.SX.sym("F", F_sp), ca.SX.sym("F_old", F_sp), ca.SX.sym("lam", F_sp.size1())
    return ca.Function("adjoint", [F, F_old, lam], [ca.densify((F - F_old).T @ lam)])


def _relative_poses(gref: np.ndarray) -> np.ndarray:
    """``D_k = gref_{k+1}^-1 gref_k`` as 12-vectors (column-major R, then p), (12, N)."""
    R = np.einsum("kji,kjl->kil", gref[1:, :3, :3], gref[:-1, :3, :3])
    p = np.einsum("kji,kj->ki", gref[1:, :3, :3], gref[:-1, :3, 3] - gref[1:, :3, 3])
    return np.concatenate([R.transpose(0, 2, 1).reshape(-1, 9), p], axis=1).T


def _poses(gref: np.ndarray, xi: np.ndarray) -> np.ndarray:
    """``gref_k exp(xi_k)`` (n, 4, 4) from chart centres (n, 4, 4) and coordinates (6, n)."""
    steps = np.array(spline._exp_map(xi.shape[1])(xi)).reshape(4, -1, 4).transpose(1, 0, 2)
    return gref @ steps


class Planner:
    """Re-solves the acceleration-cost spline of Section 3.1 (:func:`symse3.ocp.solve_spline`'s
    problem and discretisation) in milliseconds, each call warm-started from the previous one.

    ``planner = Planner(N=64, metric=None)``; ``planner.solve(g0, X0, gf, Xf, T)`` returns a
    :class:`~ocp.SplineResult` on the grid of N intervals of [0, T]. The iteration is Newton's
    method on the stage form of the NLP (module docstring), each step one generated C function
    (the Riccati recursion of :mod:`symse3.ocp.riccati`):

    * the first call starts from the double-geodesic De Casteljau curve and takes full Newton
      steps (exact Hessian) until the step is below ``tol``;
    * later calls start from the previous solution (node k from node k, twists and
      accelerations rescaled to the new T, the same charts: only the boundary data move) and
      take chord steps: the factorisation of the last Newton step with the residuals of the
      current point (:mod:`symse3.ocp.riccati`), a few per cent of a Newton step each. When they
      stop contracting (a step above half the previous one) the iteration goes on with full Newton
      steps; when a chart drifts (a pose more than ``recentre`` rad or m from its centre) the
      charts are moved to the current poses first.

    If the iteration has not converged after ``max_iter`` steps the call falls back to IPOPT
    (:func:`symse3.ocp.solve_spline`, ``stats["fallback"] = True``). The optimum is the one of
    :func:`symse3.ocp.solve_spline` for the same N and metric (tested to 1e-8 relative in J).
    ``rho``: weight of the augmented term of the terminal constraints (scaled by N / T).

    A Planner holds its warm start: give each thread (each control loop) its own; calls on one
    Planner from several threads are serialised. Its code: the library generated for N and
    the metric (cached on disk); for an N whose library is not in the cache, the horizon loop
    in CasADi's virtual machine on the stage kernels (compiled once per metric, whatever N:
    a new N compiles nothing before its first solution, about 2 s from ``import``; warm calls
    about three times slower) while that library is built in the background (-O0 in a thread,
    then optimised by a background process); the Planner moves to each as it lands (within a
    minute on 2 cores).

    Parameters
    ----------
    N : int
        The number of intervals.
    metric : symse3.metric.Metric or (6, 6) array, optional
        Positive definite; default ``double_geodesic(1, 1)``.
    tol : float
        The Newton / chord step size at which the iteration stops.
    max_iter : int
        Steps per call before the call falls back to IPOPT.
    rho : float
        The weight of the augmented term of the terminal constraints (scaled by N / T).
    recentre : float
        How far (rad or m) a node may drift from its chart centre before the charts move.

    Examples
    --------
    >>> import numpy as np
    >>> from symse3 import se3
    >>> planner = Planner(N=64)
    >>> goal = se3.exp([0.0, 0.0, 1.0, 1.0, 0.0, 0.0])
    >>> first = planner.solve(np.eye(4), np.zeros(6), goal, np.zeros(6), T=1.0)
    >>> again = planner.solve(np.eye(4), np.zeros(6), goal @ se3.exp([0, 0, 0, 0.01, 0, 0]),
    ...                       np.zeros(6), T=1.0)
    >>> first.stats["solver"], again.stats["chord_steps"] > 0, again.poses.shape
    ('riccati', True, (65, 4, 4))
    """

    def __init__(self, N: int = 64, metric=None, tol: float = 1e-9, max_iter: int = 20,
                 rho: float = 10.0, recentre: float = 0.3):
        self.N = spline._check_N(N)
        self.metric = spline._as_metric(metric)
        self.tol, self.max_iter = check_real(tol, "tol"), int(max_iter)
        self.rho, self.recentre = check_real(rho, "rho"), check_real(recentre, "recentre")
        t0 = time.perf_counter()
        lib, self._pending = _library(
            self.N, np.ascontiguousarray(self.metric.M, dtype=float).tobytes())
        self.build_time = time.perf_counter() - t0
        self._use(lib)
        self._state = None       # charts, nodes, multipliers, factorisation of the last call
        self._lock = threading.Lock()

    def __repr__(self) -> str:
        return f"Planner(N={self.N}, metric={self.metric!r})"

    def reset(self) -> None:
        """Forget the previous solution: the next call starts from De Casteljau."""
        with self._lock:
            self._state = None

    def solve(self, g0, X0, gf, Xf, T: float = 1.0) -> SplineResult:
        """The acceleration-cost spline from (g0, X0) at t = 0 to (gf, Xf) at t = T (body twists
        (omega, v)); see the class docstring. Raises ValueError on bad input, and
        :class:`symse3.ocp.SolveError` only if the IPOPT fallback fails too."""
        g0, gf = check_numeric(g0, "pose", "g0"), check_numeric(gf, "pose", "gf")
        X0 = check_numeric(X0, "vec6", "X0")[:, 0]
        Xf = check_numeric(Xf, "vec6", "Xf")[:, 0]
        T = check_real(T, "T")
        if T <= 0:
            raise ValueError(f"T: expected a positive duration, got {T}")
        with self._lock:
            self._upgrade()
            return self._solve(g0, X0, gf, Xf, T)

    def _use(self, lib: dict) -> None:
        self._newton, self._chord, self._evaluate = lib["newton"], lib["chord"], lib["evaluate"]
        self._quick, self._functions = lib["quick"], lib["functions"]

    def _upgrade(self) -> None:
        """Faster code once it is there: the library generated for N once its background
        build has finished (from the stage kernels), then, after a quick build, the optimised
        library once its compile has landed (the same functions, so the warm start and the
        factorisation carry over)."""
        if self._pending is not None and self._pending.done():
            pending, self._pending = self._pending, None
            try:
                self._use(pending.result())
            except (codegen.CompileError, codegen.LoadError, OSError) as err:
                warnings.warn(f"symse3: the Planner stays on its stage kernels: {err}",
                              RuntimeWarning, stacklevel=3)
            if self._state is not None and self._state["factors"] is not None:
                self._state["factors"] = [np.array(f) for f in self._state["factors"]]
        if self._quick is None:
            return
        lib = self._quick.upgraded()
        if lib is not None:
            self._newton, self._chord, self._evaluate = (
                codegen.CFunction(lib.library, f) for f in self._functions)
        if self._quick.optimised is None:   # it landed: moved, or (damaged) never will
            self._quick = None

    # -- the iteration ---------------------------------------------------------------------

    def _initial(self, g0, X0, gf, Xf, T) -> dict:
        """A fresh state from the De Casteljau curve (charts centred on its poses)."""
        N = self.N
        gref, X, A = spline._warm_start(None, np.array([g0, gf]), np.array([X0, Xf]),
                                        np.array([0.0, T]), N)
        states = np.vstack([np.zeros((6, N + 1)), np.array(X).T, np.array(A).T])
        return {"gref": np.array(gref), "X": np.asfortranarray(states),
                "lam": np.zeros((_NX, N)), "nu": np.zeros(_NT), "T": T, "factors": None}

    def _recentred(self, state: dict) -> dict:
        """The charts moved to the current poses (the factorisation is lost)."""
        X = state["X"].copy(order="F")
        X[:6] = 0.0
        return {**state, "gref": _poses(state["gref"], state["X"][:6]), "X": X,
                "factors": None}

    def _solve(self, g0, X0, gf, Xf, T):
        t0 = time.perf_counter()
        N = self.N
        state = self._state or self._initial(g0, X0, gf, Xf, T)
        if np.abs(state["X"][:6]).max() > self.recentre:
            state = self._recentred(state)
        X = state["X"].copy(order="F")
        scale = state["T"] / T
        X[6:12] *= scale
        X[12:] *= scale**2
        gref = state["gref"]
        X[:6, 0] = se3.log(se3.inv(gref[0]) @ g0)             # the start in its chart (fixed)
        X[6:12, 0] = X0
        pt = np.r_[se3.log(se3.inv(gref[-1]) @ gf), Xf]       # the goal in the last chart
        P = np.vstack([_relative_poses(gref), np.full((1, N), T / N)])
        U, lam, nu = np.asfortranarray(X[6:, 1:]), state["lam"], state["nu"]
        rho = self.rho * N / T
        factors = state["factors"]
        newton = chords = 0
        last, converged = np.inf, False
        for _ in range(self.max_iter):
            if factors is None:                     # a Newton step, and its factorisation
                out = self._newton(X, U, P, pt, lam, nu, rho)
                (dx, du, lam_n, nu_n), factors = out[:4], [out[-1], *out[4:-1]]
                newton, last = newton + 1, np.inf
            else:                                   # a chord step with the last factorisation
                dx, du, lam_n, nu_n = self._chord(X, U, P, pt, lam, nu, rho, *factors)
                chords += 1
            size = max(np.abs(dx).max(), np.abs(du).max())
            if not np.isfinite(size):
                break
            if size > 0.5 * last:                   # the chord steps stall: refactorise here
                factors = None
                continue
            X, U, lam, nu = X + dx, U + du, lam_n, nu_n
            if size <= self.tol:
                converged = True
                break
            if _slow_contraction(size, last, self.tol):
                factors = None                      # refactorise at the next point
            last = size
        cost, infeasibility = (np.asarray(v).item() for v in self._evaluate(X, U, P, pt))
        wall = time.perf_counter() - t0
        if not (converged and infeasibility <= 1e2 * self.tol and np.isfinite(cost)):
            return self._fallback(g0, X0, gf, Xf, T, newton + chords, wall)
        self._state = {"gref": gref, "X": X, "lam": lam, "nu": nu, "T": T,
                       "factors": factors}
        return SplineResult(
            times=np.linspace(0.0, T, N + 1), poses=_poses(gref, X[:6]),
            twists=X[6:12].T.copy(), accelerations=X[12:].T.copy(), cost=cost,
            stats={"status": "Solve_Succeeded", "iterations": newton + chords,
                   "newton_steps": newton, "chord_steps": chords, "wall_time": wall,
                   "build_time": 0.0, "success": True, "solver": "riccati", "fallback": False},
            knots=np.array([0, N]), jumps=np.zeros((0, 6)))

    def _fallback(self, g0, X0, gf, Xf, T, iterations, wall):
        """IPOPT from De Casteljau when the Newton iteration did not converge."""
        self._state = None
        result = spline.solve_spline(g0, X0, gf, Xf, T=T, N=self.N, metric=self.metric)
        result.stats.update(solver="ipopt", fallback=True, newton_iterations=iterations,
                            newton_wall_time=wall)
        return result
