"""The acceleration-cost motion of a robot: the paper's J (Section 3.1, eq. 8) of the end-effector
curve, minimised over the joint trajectory subject to the joint limits.

``solve_robot_motion(robot, q0, gf, T)`` finds the joint trajectory from the joint state
``(q0, dq0)`` at t = 0 to the end-effector pose ``gf`` with body twist ``Xf`` at t = T that
minimises

    J_eps = int_0^T <nabla_gammadot gammadot, nabla_gammadot gammadot>_M dt
            + eps int_0^T |ddq|^2 dt,          gamma(t) = fk(q(t))

subject to the joint position, velocity and torque limits. The first term is the paper's J of
the end-effector curve (for the chosen metric M: ``U = Xdot + nabla_X X``, Prop. 1, with
``X = J(q) dq`` and ``Xdot = J(q) ddq + Jdot(q, dq) dq``). The second is a joint-space
regularisation: the robot is redundant (9 joints for 6 end-effector coordinates on the mobile
manipulator), so J alone leaves the self-motions free; ``eps`` (``regularization``, default
1e-2, units of J per (rad/s^2)^2 s) picks the one with the least joint acceleration.

Discretisation (:mod:`symse3.ocp.trajectory`): N intervals of equal length h = T / N with constant
jerk on each (the states ``(q, dq, ddq)`` at the nodes, the jerks as controls, exact linear
dynamics: q is a C^2 cubic spline). The cost is the 3-point Gauss-Legendre quadrature of each
interval (exact for polynomials of degree 5). Limits:

* position and velocity: q is cubic and dq quadratic on each interval, so they lie in the
  convex hull of their Bernstein coefficients; bounding the coefficients (linear constraints)
  bounds the continuous trajectory, not only its samples (conservative by O(h^2));
* torque ``tau = M(q) ddq + C(q, dq) dq + g(q)`` (the symbolic inverse dynamics,
  ``robot.function("inverse_dynamics")``) is bounded at the nodes and the interval midpoints;
  after each solve the largest torque between these check points is located (Newton's method
  on ``d tau / dt`` from fine samples) and the bounds of the check points around an excess are
  tightened by it, until the continuous torque is within its limit everywhere (to 1e-7 N m).

The NLP is stage-structured (:mod:`symse3.ocp._stages`), built once per (robot, N, metric, limits)
and solved by IPOPT with exact Hessians; boundary data, T and eps are parameters.
"""

from __future__ import annotations

import concurrent.futures
import functools
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from symse3 import casteljau, ik
from symse3 import metric as _metric
from symse3._checks import check_numeric, check_real
from symse3._threads import PerThread
from symse3.ocp import _stages
from symse3.ocp._robot_limits import _ROUNDS, _margins, tighten, torque_peaks  # noqa: F401
from symse3.ocp._robot_model import CHECKS, RobotModel
from symse3.ocp.reach import check_reach
from symse3.ocp.spline import SolveError, _as_metric, _check_N
from symse3.ocp.trajectory import JointTrajectory

__all__ = ["RobotMotion", "solve_robot_motion", "torque_peaks", "tighten", "result",
           "REGULARIZATION", "CHECKS"]

#: Default weight eps of the joint-space regularisation ``eps int |ddq|^2 dt``.
REGULARIZATION = 1e-2

_IPOPT = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-10,
          "ipopt.constr_viol_tol": 1e-10, "ipopt.compl_inf_tol": 1e-10,
          "ipopt.acceptable_tol": 1e-8, "ipopt.max_iter": 500, "ipopt.bound_relax_factor": 0.0,
          "calc_lam_p": False, "calc_lam_x": False, "no_nlp_grad": True}
_WARM = {"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-6,
         "ipopt.warm_start_bound_push": 1e-9, "ipopt.warm_start_slack_bound_push": 1e-9,
         "ipopt.warm_start_mult_bound_push": 1e-9}


@dataclass(frozen=True)
class RobotMotion:
    """The result of :func:`solve_robot_motion`.

    ``times`` (N + 1,); ``q, dq, ddq, tau`` (N + 1, n): joints, rates, accelerations and the
    inverse-dynamics torques at the grid nodes; ``jerk`` (N, n). ``J``: the paper's cost of the
    end-effector curve (quadrature of each interval, independent of the solver's); ``cost``:
    the NLP objective (J plus the regularisation, discrete). ``trajectory``: the continuous
    :class:`~ocp.trajectory.JointTrajectory`, which is also the end-effector curve (``curve``).
    ``margins``: the smallest distance of each joint to each limit along the continuous
    trajectory, ``{"position", "velocity", "torque"}`` -> (n,) (negative: beyond the limit; +inf
    for unbounded joints). ``stats``: IPOPT's ``status``, total ``iterations``, refinement
    ``rounds``, ``wall_time`` and ``build_time`` (s), ``success``. ``regularization``: eps.
    """

    times: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    tau: np.ndarray
    jerk: np.ndarray
    J: float
    cost: float
    trajectory: JointTrajectory
    margins: dict
    stats: dict = field(default_factory=dict)
    regularization: float = REGULARIZATION

    @property
    def curve(self) -> JointTrajectory:
        """The end-effector curve ``fk(q(t))`` (pose, twist, acceleration at any t)."""
        return self.trajectory

    def replay(self, path, fps: int = 30, **options):
        """This motion as an offline interactive 3D replay (:func:`symse3.replay.replay`): the
        continuous trajectory sampled at ``fps``, its end-effector path and its goal.
        ``options``: those of :func:`symse3.replay.replay`. Returns the path."""
        from symse3.replay import replay

        t = np.linspace(self.times[0], self.times[-1],
                        int(round((self.times[-1] - self.times[0]) * fps)) + 1)
        q = self.trajectory.joints(t)[0]
        ee = self.trajectory.evaluate(t)[0]
        options = {"reference": ee, "goal": ee[-1], "fps": fps,
                   "title": f"{self.trajectory.robot.name}: optimal motion, J = {self.J:.4g}",
                   **options}
        return replay(self.trajectory.robot, t, q, path, **options)


# ----------------------------------------------------------------------------- the NLP


@dataclass
class _Problem:
    model: RobotModel
    stage_nlp: _stages.StageNLP
    options: dict
    build_time: float = 0.0

    def __post_init__(self):
        # an IPOPT instance is not reentrant: one per thread (cold and warm-started)
        nlp, opts = self.stage_nlp.nlp, {**self.options, **self.stage_nlp.derivatives}
        self._cold = PerThread(lambda: ca.nlpsol("robot_motion", "ipopt", nlp, opts))
        self._warm = PerThread(lambda: ca.nlpsol("robot_motion_warm", "ipopt", nlp,
                                                 {**opts, **_WARM}))

    def solver(self, warm: bool) -> ca.Function:
        """This thread's IPOPT instance (the warm one starts from given multipliers)."""
        return (self._warm if warm else self._cold).get()


@functools.cache
def _problem(robot, N: int, M_bytes: bytes, limits: bool, options: tuple = ()) -> _Problem:
    t0 = time.perf_counter()
    model = RobotModel(robot, N, _metric.Metric(np.frombuffer(M_bytes).reshape(6, 6)), limits)
    problem = _Problem(model, _stages.nlp(model), {**_IPOPT, **dict(options)})
    problem.solver(False)  # IPOPT's set-up is part of the build time
    problem.build_time = time.perf_counter() - t0
    return problem


# ----------------------------------------------------------------------------- bounds


def _bounds(robot, layout, q0, dq0, limits: bool, margin_hi, margin_lo):
    """(lbx, ubx, lbg, ubg). ``margin_hi/lo`` (2N + 1, n): tightening of the torque bounds at
    the check points (node k: row 2k, midpoint of interval k: row 2k + 1)."""
    n, N = robot.nq, layout.N
    lbx, ubx = np.full(layout.n_w, -np.inf), np.full(layout.n_w, np.inf)
    xi = layout.x_index()
    lbg, ubg = np.zeros(layout.n_g), np.zeros(layout.n_g)
    if limits:
        v = robot.velocity_limit
        for k in range(1, N + 1):
            lbx[xi[k, :n]], ubx[xi[k, :n]] = robot.lower, robot.upper
            lbx[xi[k, n:2 * n]], ubx[xi[k, n:2 * n]] = -v, v
        tmax = robot.effort_limit
        rows = layout.path_rows()
        lo = np.hstack([robot.lower, robot.lower, -v])
        hi = np.hstack([robot.upper, robot.upper, v])
        lbg[rows[:, :3 * n]], ubg[rows[:, :3 * n]] = lo, hi
        for c in range(len(CHECKS)):
            cols = rows[:, 3 * n + c * n:3 * n + (c + 1) * n]
            lbg[cols] = -tmax + margin_lo[c::2][:N]
            ubg[cols] = tmax - margin_hi[c::2][:N]
        last = layout.terminal_rows()[12:]
        lbg[last], ubg[last] = -tmax + margin_lo[-1], tmax - margin_hi[-1]
    lbx[xi[0, :n]], ubx[xi[0, :n]] = q0, q0
    lbx[xi[0, n:2 * n]], ubx[xi[0, n:2 * n]] = dq0, dq0
    return lbx, ubx, lbg, ubg


# ----------------------------------------------------------------------------- warm start


def _joint_guess(robot, q, q0, dq0, T, N):
    """Node states and jerks through the joints q (N + 1, n), clipped to the position limits,
    with rates and accelerations by finite differences (the start (q0, dq0) imposed)."""
    q = np.array(q, dtype=float)
    if q.shape != (N + 1, robot.nq) or not np.all(np.isfinite(q)):
        raise ValueError(f"warm_start: expected finite joints of shape {(N + 1, robot.nq)}, "
                         f"got {q.shape}")
    times = np.linspace(0.0, T, N + 1)
    q = np.clip(q, robot.lower, robot.upper)
    dq = np.gradient(q, times, axis=0, edge_order=2)
    ddq = np.gradient(dq, times, axis=0, edge_order=2)
    q[0], dq[0] = q0, dq0
    return times, np.hstack([q, dq, ddq]), np.diff(ddq, axis=0) / (T / N)


def _initial_guess(robot, q0, dq0, gf, Xf, T, N):
    """Node states and jerks from the De Casteljau cubic (double geodesic) to the goal, inverted
    by the differential IK (:func:`symse3.ik.track`, eq. 26), clipped to the position limits
    (rates and accelerations then from the clipped joints); the start held if the cubic is
    undefined or the IK fails."""
    g0, X0 = robot.fk(q0), robot.jacobian(q0) @ dq0
    try:
        curve = casteljau.cubic(g0, X0, gf, Xf, "double_geodesic", T)
        q = ik.track(robot, curve, q0, T / N).q
    except ValueError:
        q = np.repeat(q0[None], N + 1, axis=0)
    return _joint_guess(robot, q, q0, dq0, T, N)


# ----------------------------------------------------------------------------- solve


def _check_inputs(robot, q0, gf, T, Xf, dq0, regularization):
    if not all(hasattr(robot, a) for a in ("nq", "function", "effort_limit")):
        raise ValueError(f"robot: expected a symse3.robot.Robot, got {type(robot).__name__}")
    q0 = robot._check_numeric(q0, "q0")
    dq0 = np.zeros(robot.nq) if dq0 is None else robot._check_numeric(dq0, "dq0")
    gf = check_numeric(gf, "pose", "gf")
    Xf = np.zeros(6) if Xf is None else check_numeric(Xf, "vec6", "Xf")[:, 0]
    T = check_real(T, "T")
    if T <= 0:
        raise ValueError(f"T: expected a positive duration, got {T}")
    eps = check_real(regularization, "regularization")
    if eps <= 0:
        raise ValueError(f"regularization: expected eps > 0 (the self-motions are otherwise "
                         f"free), got {eps}")
    return q0, dq0, gf, Xf, T, eps


def check_start(robot, q0, dq0, limits: bool) -> None:
    """ValueError if the limits are on and the initial joint state (q0, dq0) is outside them:
    no motion from there can hold them."""
    if limits and (np.any(q0 < robot.lower) or np.any(q0 > robot.upper)
                   or np.any(np.abs(dq0) > robot.velocity_limit)):
        raise ValueError("q0, dq0: the initial joint state is outside the robot's limits")


def solve_robot_motion(robot, q0, gf, T: float, *, N: int = 60, Xf=None, dq0=None, metric=None,
                       limits: bool = True, regularization: float = REGULARIZATION,
                       warm_start: RobotMotion | None = None,
                       options: dict | None = None) -> RobotMotion:
    """The joint trajectory whose end-effector curve minimises the paper's J (Section 3.1,
    eq. 8, with the regularisation of the module docstring), from the joint state (q0, dq0) at
    t = 0 to the end-effector pose gf with body twist Xf at t = T, within the joint limits.

    Parameters
    ----------
    robot : symse3.robot.Robot
    q0 : (n,) array
        The initial joints, within the limits when ``limits``.
    gf : (4, 4) array
        The end-effector pose at t = T.
    T : float
        The duration (> 0).
    N : int
        The number of intervals.
    Xf : (6,) array, optional
        The end-effector body twist (omega, v) at T; default rest.
    dq0 : (n,) array, optional
        The initial joint rates; default rest.
    metric : symse3.metric.Metric or (6, 6) array, optional
        Positive definite; default ``double_geodesic(1, 1)``.
    limits : bool
        Enforce the position, velocity and torque limits of the robot (``robot.lower``,
        ``upper``, ``velocity_limit``, ``effort_limit``) along the continuous trajectory.
    regularization : float
        eps > 0 of the joint-space term.
    warm_start : RobotMotion or (N + 1, n) array, optional
        A previous motion on the same grid size (its torque tightenings and multipliers are
        reused), or joints at the grid times (e.g. an interpolation to a goal configuration);
        default: the De Casteljau cubic to the goal through the differential IK, clipped to the
        limits.
    options : dict, optional
        Extra nlpsol/IPOPT options.

    Returns
    -------
    RobotMotion
        The joints, rates, accelerations, torques and jerks at the grid nodes, J of the
        end-effector curve, the margins to the limits along the continuous trajectory and
        IPOPT's ``stats``.

    Raises
    ------
    ValueError
        Bad input, or an initial state outside the limits.
    SolveError
        IPOPT did not converge (with its ``status`` and last iterate), e.g. for a task the
        limits make infeasible; a goal beyond the tip's reach (:func:`check_reach`) is refused
        so at once, without solving (``"Unreachable_Goal"``).

    Examples
    --------
    >>> import numpy as np
    >>> from symse3 import se3, sim
    >>> from symse3.robot import mobile_manipulator
    >>> robot = mobile_manipulator()
    >>> goal = robot.fk(sim.PAPER_Q0) @ se3.exp([0.0, 0.0, 0.3, 0.2, 0.1, 0.0])
    >>> motion = solve_robot_motion(robot, sim.PAPER_Q0, goal, 3.0, N=20)
    >>> motion.stats["status"], bool(min(m.min() for m in motion.margins.values()) > -1e-6)
    ('Solve_Succeeded', True)
    >>> bool(np.abs(robot.fk(motion.q[-1]) - goal).max() < 1e-9)
    True
    """
    q0, dq0, gf, Xf, T, eps = _check_inputs(robot, q0, gf, T, Xf, dq0, regularization)
    N = _check_N(N)
    metric = _as_metric(metric)
    check_start(robot, q0, dq0, limits)
    check_reach(robot, gf, limits)
    if options is not None and not isinstance(options, dict):
        raise ValueError(f"options: expected a dict of IPOPT options, got {options!r}")
    M_bytes = np.ascontiguousarray(metric.M, dtype=float).tobytes()
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        # a cold start's guess (the IK along a De Casteljau cubic) is made while the NLP is
        # built: a new robot's compilers run at once
        guess = None if warm_start is not None else pool.submit(
            _initial_guess, robot, q0, dq0, gf, Xf, T, N)
        cached = _problem.cache_info().currsize
        prob = _problem(robot, N, M_bytes, bool(limits), tuple(sorted((options or {}).items())))
        build_time = prob.build_time if _problem.cache_info().currsize > cached else 0.0
    layout = prob.stage_nlp.layout
    p = np.concatenate([np.tile([T / N, eps], N), gf[:3, :3].ravel(order="F"), gf[:3, 3], Xf])
    n_checks = len(CHECKS) * N + 1
    if isinstance(warm_start, np.ndarray):
        _, x, jerk = _joint_guess(robot, warm_start, q0, dq0, T, N)
        hi, lo, lam = np.zeros((n_checks, robot.nq)), np.zeros((n_checks, robot.nq)), None
    elif warm_start is not None:
        if not isinstance(warm_start, RobotMotion) or len(warm_start.times) != N + 1:
            raise ValueError("warm_start: expected a RobotMotion with the same N, or joints "
                             f"({N + 1}, {robot.nq})")
        x = np.hstack([warm_start.q, warm_start.dq, warm_start.ddq])
        jerk = warm_start.jerk
        hi, lo = warm_start.stats["margin_hi"].copy(), warm_start.stats["margin_lo"].copy()
        lam = warm_start.stats.get("lam_g"), warm_start.stats.get("lam_x")
        if lam[0] is None or lam[0].shape != (layout.n_g,):
            lam = None
    else:
        _, x, jerk = guess.result()
        hi, lo = np.zeros((n_checks, robot.nq)), np.zeros((n_checks, robot.nq))
        lam = None
    w0 = layout.pack(x, jerk)
    times = np.linspace(0.0, T, N + 1)
    iterations, wall, rounds = 0, 0.0, 0
    for rounds in range(1, _ROUNDS + 1):  # noqa: B007 (rounds is reported)
        lbx, ubx, lbg, ubg = _bounds(robot, layout, q0, dq0, limits, hi, lo)
        solver = prob.solver(warm=lam is not None)
        args = {"x0": w0, "p": p, "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}
        if lam is not None:
            args.update(lam_g0=lam[0], lam_x0=lam[1])
        t0 = time.perf_counter()
        sol = solver(**args)
        wall += time.perf_counter() - t0
        st = solver.stats()
        iterations += int(st["iter_count"])
        w0, lam = np.array(sol["x"]).ravel(), (np.array(sol["lam_g"]).ravel(),
                                                np.array(sol["lam_x"]).ravel())
        x, jerk = layout.unpack(w0)
        traj = _trajectory(robot, times, x, jerk)
        peaks = torque_peaks(traj)
        if not st["success"] or not limits or not tighten(traj, hi, lo, peaks):
            break
    return result(metric, traj, float(sol["f"]), st["return_status"], bool(st["success"]), eps,
                  hi, lo, {"iterations": iterations, "rounds": rounds, "wall_time": wall,
                           "build_time": build_time, "lam_g": lam[0], "lam_x": lam[1]}, peaks)


def _trajectory(robot, times, x, jerk) -> JointTrajectory:
    n = robot.nq
    return JointTrajectory(robot, times, x[:, :n], x[:, n:2 * n], x[:, 2 * n:], jerk)


def end_effector_cost(traj: JointTrajectory, metric, n: int = 6) -> float:
    """J of the end-effector curve (Section 3.1) by n-point Gauss-Legendre quadrature on every
    interval of the grid (as :func:`symse3.ocp.acceleration_cost` with the grid's knots), with one
    evaluation of the curve."""
    c, w = _stages.gauss_legendre(n)
    h = np.diff(traj.times)[:, None]
    ts = (traj.times[:-1, None] + h * c[None, :]).ravel()
    _, X, Xdot = traj.evaluate(ts)
    U = metric.covariant_acceleration(X, Xdot)          # a batch (m, 6), one C call
    return float(np.einsum("i,ij,jk,ik->", (h * w[None, :]).ravel(), U, metric.M, U))


def result(metric, traj: JointTrajectory, cost: float, status: str, success: bool, eps: float,
           hi, lo, stats: dict, peaks=None) -> RobotMotion:
    """The RobotMotion of a solution (J and the margins along the continuous trajectory);
    raises SolveError (with the motion as ``iterate``) if the solver did not succeed."""
    robot = traj.robot
    top, bottom = torque_peaks(traj) if peaks is None else peaks
    motion = RobotMotion(
        times=traj.times, q=traj.q, dq=traj.dq, ddq=traj.ddq, tau=traj.torques(traj.times),
        jerk=traj.jerk, J=end_effector_cost(traj, metric), cost=cost,
        trajectory=traj, margins=_margins(robot, traj, top, bottom),
        stats={"status": status, "success": success, **stats, "margin_hi": hi,
               "margin_lo": lo}, regularization=eps)
    if not success:
        raise SolveError(f"the solver did not converge: {status} after {stats['iterations']} "
                         f"iterations", status, stats["iterations"], motion)
    return motion
