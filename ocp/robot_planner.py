"""Fast re-solves of the robot motion problem (:func:`symse3.ocp.solve_robot_motion`).

The same NLP (:mod:`symse3.ocp._robot_model`: constant jerk per interval, the end-effector J plus
the regularisation, the limits along the continuous trajectory), solved by the primal-dual
interior-point method of :mod:`symse3.ocp.interior`: each iteration ONE call (the derivative
blocks of the per-point functions, the residuals, one Riccati factorisation with Mehrotra's
predictor and corrector, the step; its stage kernels compiled once per robot, for every N),
warm-started from the previous solution and its multipliers. The first call goes through IPOPT
(:func:`symse3.ocp.solve_robot_motion`), whose multipliers then start the next call, or, with
``cold="interior-point"``, through the same interior point from IPOPT's guess and with IPOPT's
globalisation (:mod:`symse3.ocp._cold_start`); any call the interior point does not finish goes
through IPOPT. The torque tightenings between check points are kept from call to call and
refined as in :func:`symse3.ocp.solve_robot_motion` (a warm call by 1.5 times each excess:
:data:`_WARM_GAIN`).
"""

from __future__ import annotations

import concurrent.futures
import threading
import time

import numpy as np

from symse3._checks import check_real
from symse3.ocp import robot as _robot
from symse3.ocp._robot_model import RobotModel, point_functions
from symse3.ocp.interior import InteriorPoint
from symse3.ocp.reach import check_reach
from symse3.ocp.spline import _as_metric, _check_N

__all__ = ["RobotPlanner"]

#: The complementarity of the interior point's duals at a warm start (from the previous
#: solution, or from IPOPT's multipliers). Measured on the paper robot: 1e-6 took 4-5
#: iterations, 1e-7 and 1e-8 3-4, 1e-9 up to 6 (too close to the boundary).
_MU_WARM = 1e-8
#: A warm call tightens the torque bounds by this times each excess (a cold one by the excess,
#: as solve_robot_motion does): each round's excess is 0.2-0.3 of the last one's, so bumps of
#: the excess alone take 2-6 rounds of 2-3 iterations on the tests' tightened robot, 1.5 times
#: 1-3 (16 receding calls, N = 60: 104 ms in the median against 152 ms), the torque then up to
#: about 1e-5 N m inside its limit instead of on it (J about 5e-6 relative higher).
_WARM_GAIN = 1.5


class RobotPlanner:
    """``planner = RobotPlanner(robot, N=60)``; ``planner.solve(q0, gf, T, Xf=None, dq0=None)``
    returns a :class:`~ocp.RobotMotion` like :func:`symse3.ocp.solve_robot_motion` with the same
    arguments (module docstring for the method). ``stats["solver"]`` is "interior-point" or
    "ipopt" (first call, or fallback). A RobotPlanner holds its warm start: one per thread
    (calls from several threads on one planner are serialised).

    Parameters
    ----------
    robot : symse3.robot.Robot
    N : int
        The number of intervals of every plan.
    metric : symse3.metric.Metric or (6, 6) array, optional
        The metric of J; default ``double_geodesic(1, 1)``.
    limits : bool
        Hold the position, velocity and torque limits (as :func:`~symse3.ocp.solve_robot_motion`).
    regularization : float
        eps > 0 of the joint-space term.
    tol : float
        The primal tolerance of the interior point (its dual one is 1e-7, its complementarity
        1e-11).
    max_iter : int
        Interior-point iterations per call before the call falls back to IPOPT.
    cold : {"ipopt", "interior-point"}
        How a call without a warm start (the first, or after :meth:`reset`) is solved: by IPOPT
        (:func:`~symse3.ocp.solve_robot_motion`, the default) or by the interior point from the
        same guess with IPOPT's globalisation (:mod:`symse3.ocp._cold_start`; IPOPT still
        solves a cold call made before the interior point is built, rather than wait for it),
        IPOPT taking over when it does not converge. Both reach a
        local optimum: on the report's 50 study tasks it converges on 37 of the 41 that IPOPT
        solves from that guess, on 33 to the same one (docs/ocp.md).
    specialised : bool
        How the interior point is compiled. False (default): its stage kernels once per robot
        and metric, for every N (in the background during the first call; with an empty cache
        at -O0 first, about 6 s for the paper robot; a new N compiles nothing), the horizon
        loop in CasADi's virtual machine; True: the whole
        iteration generated to C for this N (minutes of gcc and an 11 MB source for the paper
        robot, per N), the same iterates, a warm re-solve about 1.1x faster (docs/ocp.md).

    Examples
    --------
    >>> from symse3 import se3, sim
    >>> from symse3.robot import mobile_manipulator
    >>> robot = mobile_manipulator()
    >>> planner = RobotPlanner(robot, N=60)
    >>> goal = robot.fk(sim.PAPER_Q0) @ se3.exp([0.0, 0.0, 0.3, 0.2, 0.1, 0.0])
    >>> planner.solve(sim.PAPER_Q0, goal, 3.0).stats["solver"]
    'ipopt'
    >>> planner.solve(sim.PAPER_Q0, goal @ se3.exp([0, 0, 0, 0.01, 0, 0]), 3.0).stats["solver"]
    'interior-point'
    """

    def __init__(self, robot, N: int = 60, metric=None, limits: bool = True,
                 regularization: float = _robot.REGULARIZATION, tol: float = 1e-8,
                 max_iter: int = 40, cold: str = "ipopt", specialised: bool = False):
        if cold not in ("ipopt", "interior-point"):
            raise ValueError(f"cold: expected 'ipopt' or 'interior-point', got {cold!r}")
        self.robot, self.N, self.limits, self.cold = robot, _check_N(N), bool(limits), cold
        self.metric = _as_metric(metric)
        self.regularization = check_real(regularization, "regularization")
        self.tol, self.max_iter = check_real(tol, "tol"), int(max_iter)
        # the interior point is built (and compiled) in the background: the first call goes
        # through IPOPT and needs only the per-point C
        pool = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="symse3-planner")
        self._building = pool.submit(self._timed, bool(specialised), time.perf_counter())
        pool.shutdown(wait=False)
        self._last = None     # (RobotMotion, interior-point duals or None)
        self._lock = threading.Lock()

    def _timed(self, specialised: bool, t0: float) -> tuple[InteriorPoint, float]:
        return self._interior_point(specialised), time.perf_counter() - t0

    @property
    def ip(self) -> InteriorPoint:
        """The interior point (waits for its build: from the constructor on, in the
        background; the first call returns once it is built)."""
        return self._building.result()[0]

    @property
    def build_time(self) -> float:
        """Seconds from the constructor to the interior point built (waits for it)."""
        return self._building.result()[1]

    def _interior_point(self, specialised: bool) -> InteriorPoint:
        robot, n = self.robot, self.robot.nq
        nodes = np.arange(2 * n) if self.limits else np.zeros(0, int)
        args = (12, nodes, nodes, np.r_[np.zeros(2 * n), np.ones(n)], f"{robot.name}_motion")
        if specialised:
            model = RobotModel(robot, self.N, self.metric, self.limits, compiled=False)
            return InteriorPoint(model, *args, specialised=True)
        # the per-point C (shared with IPOPT's path) compiles beside the interior point's
        # kernels: two compilers on two cores
        with concurrent.futures.ThreadPoolExecutor(1) as pool:
            compiled = pool.submit(point_functions, robot)

            def model(ready: bool) -> RobotModel:
                points = compiled.result() if ready else point_functions(robot, False)
                return RobotModel(robot, self.N, self.metric, self.limits, points=points)

            return InteriorPoint(model, *args)

    def __repr__(self) -> str:
        return f"RobotPlanner({self.robot.name!r}, N={self.N}, limits={self.limits})"

    def reset(self) -> None:
        """Forget the previous solution (the next call is a cold one, see ``cold``)."""
        with self._lock:
            self._last = None

    def solve(self, q0, gf, T: float, *, Xf=None, dq0=None) -> _robot.RobotMotion:
        """The motion of :func:`~symse3.ocp.solve_robot_motion` for (q0, dq0) -> (gf, Xf) in T."""
        q0, dq0, gf, Xf, T, eps = _robot._check_inputs(self.robot, q0, gf, T, Xf, dq0,
                                                       self.regularization)
        _robot.check_start(self.robot, q0, dq0, self.limits)  # as a fresh planner (IPOPT) does
        check_reach(self.robot, gf, self.limits)
        with self._lock:
            # a cold call does not wait for the interior point's build: IPOPT meanwhile
            cold_ip = self.cold == "interior-point" and self._building.done()
            if self._last is not None or cold_ip:
                motion = self._interior(q0, dq0, gf, Xf, T)
                if motion is not None:
                    return motion
            return self._ipopt(q0, dq0, gf, Xf, T)

    def _ipopt(self, q0, dq0, gf, Xf, T):
        warm = self._last[0] if self._last is not None else None
        motion = _robot.solve_robot_motion(
            self.robot, q0, gf, T, N=self.N, Xf=Xf, dq0=dq0, metric=self.metric,
            limits=self.limits, regularization=self.regularization, warm_start=warm)
        motion.stats["solver"] = "ipopt"
        self._building.result()  # a build error is raised here; the next call does not wait
        self._last = (motion, None)
        return motion

    # -- the interior point ---------------------------------------------------------------

    def _problem_data(self, q0, dq0, gf, Xf, T, hi, lo):
        """P, pt and the interior point's bounds from those of the IPOPT NLP."""
        L, n = self.ip.layout, self.robot.nq
        P = np.vstack([np.full(L.N, T / L.N), np.full(L.N, self.regularization)])
        pt = np.r_[gf[:3, :3].ravel(order="F"), gf[:3, 3], Xf]
        lbx, ubx, lbg, ubg = _robot._bounds(self.robot, L, q0, dq0, self.limits, hi, lo)
        xi = L.x_index()[:, :2 * n] if self.limits else L.x_index()[:, :0]
        node_lo, node_hi = lbx[xi].T, ubx[xi].T                 # (2n, N + 1)
        node_lo[:, 0], node_hi[:, 0] = -np.inf, np.inf          # x_0 is fixed
        rows, trows = L.path_rows(), L.terminal_rows()[12:]
        return P, pt, (np.vstack([lbg[rows].T, node_lo[:, :-1]]),
                       np.vstack([ubg[rows].T, node_hi[:, :-1]]),
                       np.r_[lbg[trows], node_lo[:, -1]], np.r_[ubg[trows], node_hi[:, -1]])

    def _duals_from_ipopt(self, motion, X, U, P, pt, bounds):
        """Interior-point duals from IPOPT's multipliers of the same NLP (``lam_g`` of the
        gaps, path and terminal rows; ``lam_x`` of the node bounds)."""
        L, n = self.ip.layout, self.robot.nq
        lam_g, lam_x = motion.stats["lam_g"], motion.stats["lam_x"]
        xi = L.x_index()[:, :2 * n] if self.limits else L.x_index()[:, :0]
        node = lam_x[xi].T
        node[:, 0] = 0.0
        return self.ip.duals(X, U, P, pt, self.ip.bounds(*bounds), _MU_WARM, floor=1e-3,
                             lam=lam_g[L.gap_rows()].T, nu=lam_g[L.terminal_rows()[:12]],
                             zs=np.vstack([lam_g[L.path_rows()].T, node[:, :-1]]),
                             zt=np.r_[lam_g[L.terminal_rows()[12:]], node[:, -1]])

    def _warm_start(self, q0, dq0):
        """The previous solution moved to the new start, its duals (None: IPOPT's) and its
        torque tightenings."""
        last, duals = self._last
        n = self.robot.nq
        X = np.hstack([last.q, last.dq, last.ddq]).T.copy(order="F")
        X[:n, 0], X[n:2 * n, 0] = q0, dq0
        return (X, last.jerk.T.copy(order="F"), duals, last.stats["margin_hi"].copy(),
                last.stats["margin_lo"].copy())

    def _interior(self, q0, dq0, gf, Xf, T):
        t0 = time.perf_counter()
        out, gain = None, 1.0
        if self._last is not None:
            gain = _WARM_GAIN
            X, U, duals, hi, lo = self._warm_start(q0, dq0)
            P, pt, bounds = self._problem_data(q0, dq0, gf, Xf, T, hi, lo)
            if duals is None:
                duals = self._duals_from_ipopt(self._last[0], X, U, P, pt, bounds)
        else:   # the first round from the cold guess of solve_robot_motion, no tightenings
            hi, lo = (np.zeros((len(_robot.CHECKS) * self.N + 1, self.robot.nq))
                      for _ in range(2))
            P, pt, bounds = self._problem_data(q0, dq0, gf, Xf, T, hi, lo)
            _, x, jerk = _robot._initial_guess(self.robot, q0, dq0, gf, Xf, T, self.N)
            out = self.ip.solve_cold(x.T, jerk.T, P, pt, *bounds, tol=self.tol)
        iterations, rounds = 0, 0
        times = np.linspace(0.0, T, self.N + 1)
        for rounds in range(1, _robot._ROUNDS + 1):  # noqa: B007 (reported)
            if out is None:
                out = self.ip.solve(X, U, P, pt, *bounds, duals=duals, tol=self.tol,
                                    max_iter=self.max_iter, mu_warm=_MU_WARM)
            iterations += out["iterations"]
            if not out["converged"]:  # a non-finite iterate never is: IPOPT takes over
                return None
            X, U, duals = out["X"], out["U"], out["duals"]
            traj = _robot._trajectory(self.robot, times, X.T, U.T)
            peaks = _robot.torque_peaks(traj)
            if not self.limits or not _robot.tighten(traj, hi, lo, peaks, gain):
                break
            P, pt, bounds = self._problem_data(q0, dq0, gf, Xf, T, hi, lo)
            out = None
        wall = time.perf_counter() - t0
        motion = _robot.result(self.metric, traj, out["cost"], "Solve_Succeeded", True,
                               self.regularization, hi, lo,
                               {"iterations": iterations, "rounds": rounds, "wall_time": wall,
                                "build_time": 0.0, "solver": "interior-point"}, peaks)
        self._last = (motion, duals)
        return motion

