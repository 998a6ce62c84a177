"""Crocoddyl, the field's reference robot OCP library, on the paper robot: for bench_ocp.py.

The same URDF and armature (``robot.pin_model``), N intervals of T / N; FDDP (unconstrained) and
BoxFDDP (torque box) with explicit Euler or RK4 integration and Pinocchio's analytic
derivatives. The problems differ from ours (docs/benchmarks.md): a tracking cost instead of the
covariant acceleration of the end effector, the goal pose and twist as terminal penalties
instead of hard constraints, and no position or velocity limits (BoxFDDP: torques at the nodes
only).

Crocoddyl needs its own virtual environment: the crocoddyl 3.2.1 wheel beside pin 4.1.0 computes
garbage (forward dynamics of about 1e-310); crocoddyl 3.1.0 with pin 3.8.0 is correct::

    python3 -m venv .venv-crocoddyl
    .venv-crocoddyl/bin/pip install -e ".[crocoddyl]"
    .venv-crocoddyl/bin/python bench/bench_ocp.py --fast-only

:func:`problem_check` refuses (saying why) when its forward dynamics differ from ``pin.aba``.
"""

from __future__ import annotations

import numpy as np

from symse3 import se3

#: terminal penalty weights (goal placement, goal twist) and running regularisation weights
#: (state, torque): stiff enough that FDDP reaches the goal to a few millimetres
WEIGHTS = {"goal": 1e5, "twist": 1e3, "state": 1e-2, "torque": 1e-4}


def problem_check(robot) -> str | None:
    """Why Crocoddyl cannot be used here (not installed, or dynamics that differ from
    ``pin.aba`` at a random state), or None."""
    try:
        import crocoddyl
        import pinocchio as pin
    except ImportError as err:
        return f"not installed ({err}); see bench/_crocoddyl.py for its environment"
    model = robot.pin_model
    state = crocoddyl.StateMultibody(model)
    dm = crocoddyl.DifferentialActionModelFreeFwdDynamics(
        state, crocoddyl.ActuationModelFull(state), crocoddyl.CostModelSum(state, model.nv))
    dd = dm.createData()
    rng = np.random.default_rng(0)
    q, v, u = robot.random_configurations(1, rng)[0], rng.normal(size=model.nv), \
        rng.normal(size=model.nv)
    dm.calc(dd, np.r_[q, v], u)
    ref = pin.aba(model, model.createData(), q, v, u)
    err = float(np.abs(dd.xout - ref).max())
    if not np.isfinite(err) or err > 1e-9 * (1 + np.abs(ref).max()):
        return (f"crocoddyl {crocoddyl.__version__} with pinocchio {pin.__version__} computes "
                f"forward dynamics {err:.1e} away from pin.aba: a mismatched pair of wheels")
    return None


class Crocoddyl:
    """A Crocoddyl problem from (q0, dq0) to the goal pose and end twist in T, re-solved with
    a new goal from its previous solution (``warm``) or from rest at q0."""

    def __init__(self, robot, N: int, T: float, integrator: str = "euler", box: bool = False):
        import crocoddyl
        import pinocchio as pin

        self.pin, self.N, self.robot = pin, N, robot
        model = robot.pin_model
        state = crocoddyl.StateMultibody(model)
        actuation = crocoddyl.ActuationModelFull(state)
        nu, frame = actuation.nu, robot.pin_frame_id
        running = crocoddyl.CostModelSum(state, nu)
        running.addCost("state", crocoddyl.CostModelResidual(
            state, crocoddyl.ResidualModelState(state, np.zeros(state.nx), nu)),
            WEIGHTS["state"])
        running.addCost("torque", crocoddyl.CostModelResidual(
            state, crocoddyl.ResidualModelControl(state, nu)), WEIGHTS["torque"])
        terminal = crocoddyl.CostModelSum(state, nu)
        self._goal = crocoddyl.ResidualModelFramePlacement(state, frame, pin.SE3.Identity(), nu)
        self._twist = crocoddyl.ResidualModelFrameVelocity(state, frame, pin.Motion.Zero(),
                                                           pin.ReferenceFrame.LOCAL, nu)
        terminal.addCost("goal", crocoddyl.CostModelResidual(state, self._goal), WEIGHTS["goal"])
        terminal.addCost("twist", crocoddyl.CostModelResidual(state, self._twist),
                         WEIGHTS["twist"])
        step = {"euler": crocoddyl.IntegratedActionModelEuler,
                "rk4": lambda m, dt: crocoddyl.IntegratedActionModelRK(
                    m, crocoddyl.RKType.four, dt)}[integrator]
        dmodel = crocoddyl.DifferentialActionModelFreeFwdDynamics(state, actuation, running)
        run = step(dmodel, T / N)
        if box:
            run.u_lb, run.u_ub = -robot.effort_limit, robot.effort_limit
        last = step(crocoddyl.DifferentialActionModelFreeFwdDynamics(state, actuation, terminal),
                    0.0)
        self.problem = crocoddyl.ShootingProblem(np.zeros(state.nx), [run] * N, last)
        self.solver = (crocoddyl.SolverBoxFDDP if box else crocoddyl.SolverFDDP)(self.problem)
        self._previous = None

    def solve(self, q0, dq0, goal, Xf, max_iter: int = 200) -> dict:
        """Solve for the goal pose (4x4) and end twist Xf (omega, v); returns the iterations,
        the distance of the plan's end effector from the goal (m) and the plan."""
        pin = self.pin
        x0 = np.r_[q0, dq0]
        self.problem.x0 = x0
        self._goal.reference = pin.SE3(goal[:3, :3], goal[:3, 3])
        self._twist.reference = pin.Motion(se3.to_pin(np.asarray(Xf, dtype=float)))
        if self._previous is None:
            xs, us = [x0] * (self.N + 1), self.problem.quasiStatic([x0] * self.N)
        else:
            xs, us = self._previous
            xs = [x0, *xs[1:]]
        self.solver.solve(xs, us, max_iter, False)
        self._previous = ([np.array(x) for x in self.solver.xs],
                          [np.array(u) for u in self.solver.us])
        q_end = self._previous[0][-1][:self.robot.nq]
        miss = float(np.linalg.norm(self.robot.fk(q_end)[:3, 3] - goal[:3, 3]))
        return {"iterations": self.solver.iter, "goal_distance": miss,
                "converged": self.solver.isFeasible}
