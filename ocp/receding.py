"""Receding-horizon control toward a moving goal: plan, workspace controller, generated plant.

Every ``1 / rate`` seconds (default 50 Hz) the planner is called from the measured state of
the end effector, ``(g, X) = (fk(q), J(q) dq)``, to the goal's pose and twist at the end of the
horizon: predicted by its motion model (``prediction="model"``: the planner knows the circle)
or by carrying its current pose along its current body twist (``"twist"``, a screw motion:
wrong for a circle, so the end effector lags). The horizon shrinks toward an arrival time and
then stays at ``min_horizon``. The plan is the reference of the workspace controller (Prop. 3, the
dynamic pull-back) for the next period: its reference table (pose, twist, acceleration) at the
controller's 1 kHz steps feeds the code-generated simulation of the robot (:mod:`symse3.sim`),
one ``run`` of ``period / dt`` steps per plan, chained by the state. Planners:

* ``"ocp"``: :class:`symse3.ocp.Planner` (the acceleration-cost spline for the metric M,
  warm-started);
* ``"casteljau"``: the double-geodesic De Casteljau cubic of the same boundary data.

The executed motion's cost ``J = int U^T M U dt`` is measured from the simulated joints
(``U = Xdot + nabla_X X`` with X = J(q) dq, Xdot by central differences at 1 kHz).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from symse3 import casteljau, se3, sim, so3
from symse3.ocp.planner import Planner
from symse3.ocp.spline import _as_metric
from symse3.ocp.trajectory import SplineCurve

__all__ = ["CircleTarget", "run", "replay", "PLANNERS"]

PLANNERS = ("ocp", "casteljau")


@dataclass(frozen=True)
class CircleTarget:
    """A goal pose carried on a horizontal circle at constant speed, its orientation fixed:
    ``p(t) = centre + radius (cos(w t + phase), sin(w t + phase), 0)``, ``w = 2 pi / period``.
    Its body twist turns with it, so the constant-twist prediction of the planner is wrong
    except for short horizons."""

    centre: np.ndarray
    radius: float
    period: float
    rotation: np.ndarray
    phase: float = 0.0

    def pose(self, t: float) -> np.ndarray:
        a = 2 * np.pi * t / self.period + self.phase
        return se3.pose(self.rotation, self.centre + self.radius * np.array([np.cos(a),
                                                                             np.sin(a), 0.0]))

    def twist(self, t: float) -> np.ndarray:
        w = 2 * np.pi / self.period
        a = w * t + self.phase
        v = self.radius * w * np.array([-np.sin(a), np.cos(a), 0.0])
        return np.r_[np.zeros(3), self.rotation.T @ v]


def paper_target(robot, q0=sim.PAPER_Q0) -> CircleTarget:
    """A target 0.8 m ahead of and 0.2 m below fk(q0), on a circle of 0.25 m at 0.2 m/s,
    turned by 60 degrees from the start orientation."""
    g0 = robot.fk(q0)
    R = g0[:3, :3] @ so3.exp(np.radians(60.0) * np.array([0.0, 0.6, 0.8]))
    return CircleTarget(g0[:3, 3] + np.array([0.8, 0.0, -0.2]), 0.25, 2 * np.pi * 0.25 / 0.2,
                        R)


def run(planner: str = "ocp", target: CircleTarget | None = None, duration: float = 6.0,
        rate: float = 50.0, arrival: float = 3.0, min_horizon: float = 1.0, dt: float = 1e-3,
        N: int = 64, metric=None, prediction: str = "model", q0=sim.PAPER_Q0) -> dict:
    """The closed loop of the module docstring on the mobile manipulator from rest at q0.

    Returns ``times`` (K + 1,), ``q``, ``dq`` (K + 1, n), ``ee`` and ``goal`` (K + 1, 4, 4),
    the end effector's ``distance`` (m) and ``angle`` (rad) to the goal, the executed ``J``
    (metric M, default M_dg), the wall time of every plan (``plan_seconds``) and of every
    simulated period (``sim_seconds``), the planner's iterations and how many calls fell back
    to IPOPT (``fallbacks``).
    """
    from symse3.robot import mobile_manipulator

    if planner not in PLANNERS:
        raise ValueError(f"planner: expected one of {PLANNERS}, got {planner!r}")
    if prediction not in ("model", "twist"):
        raise ValueError(f"prediction: expected 'model' or 'twist', got {prediction!r}")
    metric = _as_metric(metric)
    robot = mobile_manipulator()
    target = target or paper_target(robot, q0)
    steps = int(round(1.0 / (rate * dt)))
    if steps < 1 or abs(steps * dt * rate - 1.0) > 1e-9:
        raise ValueError(f"rate: 1 / rate must be a multiple of dt = {dt}, got {rate}")
    periods = int(round(duration * rate))
    n = robot.nq
    run_c = sim.compiled_run(robot, "workspace-dynamic", "inertia_diagonal", "zoh", steps)
    p = sim.pack_parameters(robot, sim.Gains(), sim.Disturbances(), dt, q0, q0)
    x = np.concatenate([q0, np.zeros(3 * n)])
    fast = Planner(N=N, metric=metric) if planner == "ocp" else None
    local = dt * np.arange(steps + 1)
    qs, dqs, plan_s, sim_s, iterations, fallbacks = [q0], [np.zeros(n)], [], [], [], 0
    for i in range(periods):
        t = i / rate
        q, dq = x[:n], x[n:2 * n]
        g, X = robot.fk(q), robot.jacobian(q) @ dq
        T = max(arrival - t, min_horizon)
        if prediction == "model":
            gf, Xf = target.pose(t + T), target.twist(t + T)
        else:
            gf, Xf = target.pose(t) @ se3.exp(T * target.twist(t)), target.twist(t)
        t0 = time.perf_counter()
        if fast is not None:
            result = fast.solve(g, X, gf, Xf, T)
            curve = SplineCurve(result)
            iterations.append(result.stats["iterations"])
            fallbacks += bool(result.stats.get("fallback"))
        else:
            curve = casteljau.cubic(g, X, gf, Xf, "double_geodesic", T)
        plan_s.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        refs = sim.reference_table(robot, curve, local, "exact")
        states = run_c(x, refs, p)[0]
        sim_s.append(time.perf_counter() - t0)
        if not np.all(np.isfinite(states)):
            raise ValueError("receding.run: the simulation diverged")
        qs.extend(states[:n, 1:].T)
        dqs.extend(states[n:2 * n, 1:].T)
        x = states[:, -1]
    times = dt * np.arange(len(qs))
    q, dq = np.array(qs), np.array(dqs)
    ee = robot.fk(q)                                             # one batch
    goal = np.array([target.pose(t) for t in times])
    angle = so3.angle(np.einsum("nji,njk->nik", goal[:, :3, :3], ee[:, :3, :3]))
    return {"planner": planner, "times": times, "q": q, "dq": dq, "ee": ee, "goal": goal,
            "distance": np.linalg.norm(ee[:, :3, 3] - goal[:, :3, 3], axis=1), "angle": angle,
            "J": _executed_cost(robot, metric, q, dq, dt),
            "plan_seconds": np.array(plan_s), "sim_seconds": np.array(sim_s),
            "iterations": np.array(iterations), "fallbacks": fallbacks, "rate": rate,
            "arrival": arrival}


def _executed_cost(robot, metric, q, dq, dt) -> float:
    """``int U^T M U dt`` of the simulated end effector (trapezoidal over the 1 kHz samples)."""
    X = np.einsum("nij,nj->ni", robot.jacobian(q), dq)
    Xdot = np.gradient(X, dt, axis=0)
    U = metric.covariant_acceleration(X, Xdot)
    values = np.einsum("ni,ij,nj->n", U, metric.M, U)
    return float(dt * (values.sum() - 0.5 * (values[0] + values[-1])))


def replay(result: dict, path, **options):
    """A run of :func:`run` as an offline interactive 3D replay (:func:`symse3.replay.replay`):
    the robot, its end-effector path (blue), the goal's path (orange) and its last pose.
    ``options``: those of :func:`symse3.replay.replay`. Returns the path."""
    from symse3 import replay as _replay
    from symse3.robot import mobile_manipulator

    options = {"reference": result["goal"], "executed": result["ee"], "goal": result["goal"][-1],
               "title": f"Receding horizon ({result['planner']} planner): the end effector "
               "chasing a moving goal", **options}
    return _replay.replay(mobile_manipulator(), result["times"], result["q"], path, **options)
