"""The robot's physical limits: actuator saturation, joint-limit avoidance, hard stops.

The paper's controllers live in an ideal world; a real manipulator saturates its actuators, stops
at its joint limits, and must not be driven through a singularity with unbounded torques (paper
Section 1 and eq. 22: "problems of excessive magnitude of the joint torques ... can be taken care
of in standard ways"). This module holds the standard ways, as expressions that the controllers
(symse3.control) and the simulator (symse3.sim) build into their casadi.Functions:

* :func:`saturate`: the commanded torque clipped to the effort limits, ``|tau_i| <= tau_max_i``;
* :func:`joint_limit_term`: the descent of a joint-limit potential, the secondary objective of
  eq. (21) that the workspace controllers project onto the null space of the task;
* :func:`stop_torque`: the simulator's hard stop, a stiff one-sided spring-damper that never
  pulls (docs/simulator.md says why this model);
* :func:`excursions`: per joint, the time spent beyond a limit and the largest excursion;
* :class:`Limits` (``symse3.control.Limits``): the controllers' limit handling, and
  :class:`PlantLimits` (``symse3.sim.PlantLimits``): the simulated plant's limits.

Every function takes CasADi SX/MX or numpy arrays; limits that are infinite (continuous joints)
produce no term at all. The singularity-robust (damped) pseudoinverse is
:func:`symse3.redundancy.singularity_damping`, shared with the IK.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from symse3._checks import check_real, is_symbolic

__all__ = ["Limits", "PlantLimits", "NO_PLANT_LIMITS", "effort_limits", "default_margins",
           "saturate", "joint_limit_term", "stop_torque", "stop_parameters", "excursions",
           "LIMIT_GAIN", "MARGIN_REVOLUTE", "MARGIN_PRISMATIC", "STOP_TIME_CONSTANT"]

#: Default stiffness of the joint-limit term (1/s^2): the commanded self-motion acceleration per
#: unit of penetration into the margin.
LIMIT_GAIN = 100.0
#: Default width of the zone inside each limit where the joint-limit term acts: 10 deg for a
#: revolute joint, 5 cm for a prismatic one.
MARGIN_REVOLUTE = float(np.radians(10.0))
MARGIN_PRISMATIC = 0.05
#: Default time constant (s) of the simulator's hard stops (critically damped against the joint's
#: diagonal inertia): 2 ms, the stiffest that RK4 at 1 kHz (and MuJoCo's soft limits, which need
#: at least two steps) integrate well.
STOP_TIME_CONSTANT = 0.002


def _ops(*args):
    if is_symbolic(*args):
        return ca.fmax, ca.fmin, ca.if_else
    return np.maximum, np.minimum, np.where


def effort_limits(robot) -> np.ndarray:
    """The robot's actuator limits |tau_i| <= tau_max_i (N or N m); ``inf`` where the model
    gives none (a non-positive or non-finite URDF effort is read as "not given")."""
    e = np.asarray(robot.effort_limit, dtype=float)
    return np.where(np.isfinite(e) & (e > 0), e, np.inf)


def default_margins(robot) -> np.ndarray:
    """Per joint, the width of the joint-limit zone: :data:`MARGIN_REVOLUTE` or
    :data:`MARGIN_PRISMATIC`, at most a quarter of the joint's range."""
    m = np.array([MARGIN_PRISMATIC if j.kind == "prismatic" else MARGIN_REVOLUTE
                  for j in robot.chain.joints])
    span = np.asarray(robot.upper, float) - np.asarray(robot.lower, float)
    return np.where(np.isfinite(span), np.minimum(m, span / 4), m)


def saturate(tau, tau_max):
    """``tau`` clipped componentwise to ``[-tau_max, tau_max]`` (``tau_max = inf``: unchanged,
    bit for bit)."""
    fmax, fmin, _ = _ops(tau, tau_max)
    return fmin(fmax(tau, -tau_max), tau_max)


def _terms(q, lower, upper):
    """(index, finite lower?, finite upper?) of the joints with a finite limit."""
    lo, hi = np.asarray(lower, float), np.asarray(upper, float)
    return [(i, np.isfinite(lo[i]), np.isfinite(hi[i])) for i in range(len(lo))
            if np.isfinite(lo[i]) or np.isfinite(hi[i])]


def _column(values, n):
    out = [v for v in values]
    return ca.vertcat(*out) if any(isinstance(v, (ca.SX, ca.MX)) for v in out) \
        else np.array([float(v) for v in out]).reshape(n)


def joint_limit_term(q, lower, upper, gain, margin):
    """The joint-limit objective of eq. (21): ``-d psi_L``, with

    ``psi_L = 1/2 sum_i k_i (max(0, q_i - (upper_i - m_i))^2 + max(0, lower_i + m_i - q_i)^2)``,

    zero while every joint is more than its margin ``m_i`` inside its limits, and a one-sided
    spring (stiffness ``k_i = gain_i``, 1/s^2) inside the margin. The workspace controllers add
    it to the null-space acceleration ``ddq_0`` (control.workspace_torque_expressions), so it
    acts only through self-motions and leaves the end-effector task unchanged whenever the
    task's Jacobian has full row rank. ``lower``, ``upper``: numbers (infinite: no term);
    ``q``, ``gain``, ``margin``: n-vectors (SX or numbers).

    >>> joint_limit_term(np.array([0.95, 0.0, -0.97]), -np.ones(3), np.ones(3), 10.0, 0.1)
    array([-0.5,  0. ,  0.7])
    """
    fmax, _, _ = _ops(q, gain, margin)
    n = len(np.asarray(lower))
    k = gain if is_symbolic(gain) or np.ndim(gain) else np.full(n, float(gain))
    m = margin if is_symbolic(margin) or np.ndim(margin) else np.full(n, float(margin))
    out = [0.0] * n
    for i, has_lo, has_hi in _terms(q, lower, upper):
        if has_hi:
            out[i] = out[i] - k[i] * fmax(0, q[i] - (upper[i] - m[i]))
        if has_lo:
            out[i] = out[i] + k[i] * fmax(0, lower[i] + m[i] - q[i])
    return _column(out, n)


def stop_torque(q, dq, lower, upper, stiffness, damping):
    """The generalised force of the hard stops: for a joint beyond its upper limit
    (penetration ``e = q - upper > 0``) ``-max(0, k e + d dq)``, beyond its lower limit
    ``+max(0, k e' - d dq)`` (``e' = lower - q``), zero inside: a stiff Kelvin-Voigt contact
    whose force is clipped at zero, so that it pushes the joint out and never pulls it back in
    (no sticking while it separates). ``stiffness``, ``damping``: n-vectors (0: no stop).

    >>> stop_torque(np.array([1.01, 0.0]), np.array([0.5, 0.0]), -np.ones(2), np.ones(2),
    ...             [1e3, 1e3], [10.0, 10.0])
    array([-15.,   0.])
    """
    fmax, _, where = _ops(q, dq, stiffness, damping)
    n = len(np.asarray(lower))
    out = [0.0] * n
    for i, has_lo, has_hi in _terms(q, lower, upper):
        if has_hi:
            e = q[i] - upper[i]
            out[i] = out[i] - where(e > 0, fmax(0, stiffness[i] * e + damping[i] * dq[i]), 0)
        if has_lo:
            e = lower[i] - q[i]
            out[i] = out[i] + where(e > 0, fmax(0, stiffness[i] * e - damping[i] * dq[i]), 0)
    return _column(out, n)


def stop_parameters(robot, q, time_constant: float = STOP_TIME_CONSTANT,
                    damping_ratio: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(stiffness, damping) of the hard stops: each joint's stop is a spring-damper of natural
    frequency ``w = 1 / time_constant`` and damping ratio ``damping_ratio`` against the joint's
    diagonal inertia ``M_ii(q)`` (armature included): ``k = M_ii w^2``, ``d = 2 zeta M_ii w``.
    At the effort limit the stop gives way by ``tau_max / k`` (0.034 deg for the Puma's wrist
    joint 5 at 2 ms). ``q`` may be symbolic (the C users' ``<robot>_sim_limits``)."""
    if not (np.isfinite(time_constant) and time_constant > 0):
        raise ValueError(f"stop time constant: expected a positive number of seconds, got "
                         f"{time_constant!r}")
    if not (np.isfinite(damping_ratio) and damping_ratio >= 0):
        raise ValueError(f"stop damping ratio: expected a number >= 0, got {damping_ratio!r}")
    M = robot.mass_matrix(q)
    inertia = ca.diag(M) if is_symbolic(q) else np.diag(M)
    w = 1.0 / time_constant
    return inertia * w ** 2, 2.0 * damping_ratio * inertia * w


def excursions(q, lower, upper, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Per joint, over a trajectory ``q`` (K+1, n) sampled every ``dt``: the time spent beyond a
    limit (s; samples beyond it times dt) and the largest excursion beyond it (rad or m; 0 if
    the joint stayed inside)."""
    q = np.asarray(q, dtype=float)
    beyond = np.maximum(q - np.asarray(upper, float), np.asarray(lower, float) - q)
    return (beyond > 0).sum(axis=0) * dt, np.maximum(beyond.max(axis=0), 0.0)

def _per_joint(x, n, name, default=None):
    """n finite numbers from one or n; ValueError otherwise."""
    a = np.asarray(default if x is None else x, dtype=float)
    a = np.full(n, float(a)) if a.ndim == 0 else a.reshape(-1)
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected {n} finite numbers (or one), got "
                         f"{np.asarray(x).tolist()}")
    return a


# ---------------------------------------------------------------------------------------------
# the settings: the controllers' limit handling and the plant's limits
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Limits:
    """The limit handling of the controllers, all run-time values
    (docs/control.md#limits-saturation-joint-limits-singularities).

    ``saturate``: clip the commanded torque to the effort limits ``tau_max`` (default
    :func:`symse3.limits.effort_limits` of the robot; the unclipped torque stays available).
    ``limit_gain`` (1/s^2) and ``limit_margin`` (rad or m per joint, default
    :func:`symse3.limits.default_margins`): the joint-limit term of eq. (21) in the null space of
    the task (0 turns it off). ``damping``, ``mu0``, ``length``: the singularity-robust
    pseudoinverse (:func:`symse3.redundancy.singularity_damping`; ``damping = 0``: the undamped
    inverse). Defaults: all on; the damping acts only where the normalised manipulability of
    ``J J^T`` falls below ``mu0`` = 0.005 (at least 0.157 on every reference of the study, 0.001
    through the wrist singularity; docs/control.md).
    """

    saturate: bool = True
    tau_max: object = None
    limit_gain: object = LIMIT_GAIN
    limit_margin: object = None
    damping: float = 0.1
    mu0: float = 0.005
    length: float = 0.5

    @classmethod
    def off(cls) -> Limits:
        """No saturation, no joint-limit term, no damping: the ideal controllers of the paper."""
        return cls(saturate=False, limit_gain=0.0, damping=0.0)

    def vectors(self, robot) -> dict[str, np.ndarray]:
        """Checked run-time inputs of the controller Functions: ``tau_max``, ``k_limit``,
        ``limit_margin`` (n each), ``sr_damping``, ``sr_mu0``, ``sr_length``; ValueError if bad."""
        n = robot.nq
        tau_max = effort_limits(robot) if self.tau_max is None else \
            np.asarray(self.tau_max, dtype=float) * np.ones(n)
        if tau_max.shape != (n,) or np.any(np.isnan(tau_max)) or np.any(tau_max <= 0):
            raise ValueError(f"tau_max: expected {n} positive limits (inf: none), got "
                             f"{np.asarray(self.tau_max).tolist()}")
        if not self.saturate:
            tau_max = np.full(n, np.inf)
        k = _per_joint(self.limit_gain, n, "limit_gain")
        margin = _per_joint(self.limit_margin, n, "limit_margin",
                         default=default_margins(robot))
        damping, mu0, length = (check_real(getattr(self, a), a) for a in ("damping", "mu0",
                                                                           "length"))
        if np.any(k < 0) or np.any(margin < 0) or damping < 0 or not 0 < mu0 <= 1 or length <= 0:
            raise ValueError(f"limits: expected limit_gain, limit_margin, damping >= 0, mu0 in "
                             f"(0, 1] and length > 0, got {self}")
        return {"tau_max": tau_max, "k_limit": k, "limit_margin": margin,
                "sr_damping": np.array([damping]), "sr_mu0": np.array([mu0]),
                "sr_length": np.array([length])}


@dataclass(frozen=True)
class PlantLimits:
    """The robot's physical limits in the simulated plant (``simulate(..., limits=True)``).

    ``saturation``: the actuators deliver at most their effort limits
    (:func:`symse3.limits.effort_limits`), whatever is commanded. ``stops``: every joint with
    finite limits has a hard stop, a stiff one-sided spring-damper
    (:func:`symse3.limits.stop_torque`) of time constant ``time_constant`` (s) and damping ratio
    ``damping_ratio`` against the joint's diagonal inertia at the start
    (:func:`symse3.limits.stop_parameters`). docs/simulator.md#limits says why this model.
    """

    saturation: bool = True
    stops: bool = True
    time_constant: float = STOP_TIME_CONSTANT
    damping_ratio: float = 1.0

    def vectors(self, robot, q0) -> dict[str, np.ndarray]:
        """``effort``, ``stop_stiffness``, ``stop_damping`` (n each) of the parameter vector."""
        n = robot.nq
        effort = effort_limits(robot) if self.saturation else np.full(n, np.inf)
        k, d = np.zeros(n), np.zeros(n)
        if self.stops:
            k, d = stop_parameters(robot, q0, check_real(self.time_constant,
                                                                "time_constant"),
                                          check_real(self.damping_ratio, "damping_ratio"))
        return {"effort": effort, "stop_stiffness": k, "stop_damping": d}


#: No limits in the plant: unbounded actuators, no stops (the paper's ideal world).
NO_PLANT_LIMITS = PlantLimits(saturation=False, stops=False)
