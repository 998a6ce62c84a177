"""A 10 s closed-loop simulation at 1 kHz with RK4: generated C vs a Python loop (pin.aba + numpy).

The mobile manipulator under the workspace controller with the dynamic pull-back, from the
paper setting's initial error along a De Casteljau reference (symse3.sim); RK4 with the torque
held over each 1 ms step, 4 forward-dynamics evaluations per step (40,000 in 10 s). Measured side
by side in one run:

* ours: ``symse3.sim.simulate(..., compiled=True)``, the whole run one generated C function
  (``mapaccum`` of the step) called once from Python through ctypes (wall time of the call); and
  the same run timed in a C loop by ``codegen.time_c`` (no Python at all);
* the equivalent Python loop: per step the numpy + Pinocchio controller of bench_controller.py
  and RK4 with four ``pin.aba`` calls. It is run for the first 1 s (1,000 steps) and its time
  scaled by 10 (it is linear in the number of steps); its state after 1 s is compared with ours.

Targets: >= 100x faster than real time, >= 20x faster than the Python loop.

Run: ``python bench/bench_sim.py``.
"""

from __future__ import annotations

import time

import _record  # bench/_record.py (the script's folder is on the path)
import numpy as np
import pinocchio as pin
from bench_controller import NumpyController

from symse3 import codegen, sim
from symse3.robot import mobile_manipulator

DURATION, DT, PY_SECONDS = 10.0, 1e-3, 1.0


def reference_curve(robot):
    """A reference like the paper setting's, held at rest afterwards: a De Casteljau cubic from
    fk(PAPER_Q0) to a pose 1.2 m and 90 deg away that ends at rest, T = 8 s, then held. (The
    paper's 150 deg pushes wrist joint 5 onto its +100 deg stop from about 6 s on, and the run
    ends 0.13 rad off; at 90 deg the joint stays within 88.5 deg and the run ends 9e-6 rad and
    5e-6 m off.)"""
    from symse3 import casteljau, se3, so3

    g0 = robot.fk(sim.PAPER_Q0)
    Rf = so3.exp(np.radians(90.0) * np.array([1.0, -1.0, 1.0]) / np.sqrt(3.0)) @ g0[:3, :3]
    gf = se3.pose(Rf, g0[:3, 3] + [1.2, 0.0, 0.0])
    X0 = np.r_[0.0, 0.0, 0.15, g0[:3, :3].T @ [0.25, 0.0, 0.0]]
    return casteljau.cubic(g0, X0, gf, np.zeros(6), "double_geodesic", 8.0)


def python_loop(robot, refs, x0, steps):
    """RK4 with the torque held: the numpy + Pinocchio controller, pin.aba four times a step."""
    model, data = robot.pin_model, robot.pin_model.createData()
    ctrl = NumpyController(robot)
    n = robot.nq
    q, dq = x0[:n].copy(), x0[n:2 * n].copy()
    for k in range(steps):
        col = refs[:, k]
        gr = col[:16].reshape(4, 4, order="F")
        tau = ctrl(q, dq, gr, col[16:22], col[22:28])
        a1 = pin.aba(model, data, q, dq, tau)
        q2, v2 = q + DT / 2 * dq, dq + DT / 2 * a1
        a2 = pin.aba(model, data, q2, v2, tau)
        q3, v3 = q + DT / 2 * v2, dq + DT / 2 * a2
        a3 = pin.aba(model, data, q3, v3, tau)
        q4, v4 = q + DT * v3, dq + DT * a3
        a4 = pin.aba(model, data, q4, v4, tau)
        q = q + DT / 6 * (dq + 2 * v2 + 2 * v3 + v4)
        dq = dq + DT / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    return q, dq


def main() -> None:
    run_record = _record.Run("sim", "the Python loop's wall time / this row's", "the generated "
                             "C call: median of 5 runs; timed in C: median of 5 repeats; the "
                             f"Python loop: one {PY_SECONDS:g} s run, scaled")
    robot = mobile_manipulator()
    curve = reference_curve(robot)
    q0 = sim.PAPER_Q0 + sim.PAPER_INITIAL_ERROR
    kw = dict(controller="workspace-dynamic", q0=q0, duration=DURATION, dt=DT,
              q_reference0=sim.PAPER_Q0)
    steps = int(round(DURATION / DT))
    sim.simulate(robot, curve, **kw)  # build, compile (cached) and warm up
    walls = [sim.simulate(robot, curve, **kw).wall_time for _ in range(5)]
    res = sim.simulate(robot, curve, **kw)
    wall = float(np.median(walls))
    run = sim.run_function(robot, "workspace-dynamic", "inertia_diagonal", "zoh", steps)
    refs = sim.reference_table(robot, curve, DT * np.arange(steps + 1))
    x0 = np.concatenate([res.q[0], res.dq[0], np.zeros(2 * robot.nq)])
    x0[2 * robot.nq:3 * robot.nq] = res.tau[0]
    c_loop = codegen.time_c(run, [x0, refs, res.params], inner=1, repeats=5)

    py_steps = int(round(PY_SECONDS / DT))
    t0 = time.perf_counter()
    q_py, dq_py = python_loop(robot, refs, x0, py_steps)
    py = (time.perf_counter() - t0) * steps / py_steps
    diff = max(np.abs(q_py - res.q[py_steps]).max(), np.abs(dq_py - res.dq[py_steps]).max())

    print(f"Closed loop, {DURATION:g} s at {1 / DT:g} Hz, RK4 ({4 * steps:,} forward-dynamics "
          "evaluations), workspace controller (dynamic pull-back), mobile manipulator")
    head = f"{'simulation':<46}{'wall [s]':>10}{'x real time':>13}{'vs Python':>11}"
    print(head)
    print("-" * len(head))
    for name, t in (("generated C, one call from Python (ctypes)", wall),
                    ("generated C, timed in C (codegen.time_c)", c_loop),
                    (f"Python loop, pin.aba + numpy (1 s run x {steps // py_steps})", py)):
        print(f"{name:<46}{t:>10.4f}{DURATION / t:>13.0f}{py / t:>11.1f}")
    rows = [("generated C, one call from Python (ctypes)", wall, "≥ 100x real time, ≥ 20x "
             "Python"), ("generated C, timed in C (`codegen.time_c`)", c_loop, ""),
            (f"Python loop, `pin.aba` + numpy ({PY_SECONDS:g} s run × {steps // py_steps})", py,
             "")]
    run_record.tables["main"] = _record.markdown(
        ["simulation", "wall [s]", "× real time", "Python loop / this", "targets"],
        [[name, f"{t:.3g}", f"{DURATION / t:.0f}", f"{py / t:.3g}x", target]
         for name, t, target in rows])
    run_record.numbers.update({
        "real time factor": DURATION / wall, "ratio": py / wall, "C step us": 1e6 * wall / steps,
        "Python step us": 1e6 * py / steps, "C timed in C step us": 1e6 * c_loop / steps,
        "agreement": float(diff)})
    run_record.save()
    print(f"per step: C {1e6 * wall / steps:.2f} us, Python {1e6 * py / steps:.0f} us; "
          f"state after {PY_SECONDS:g} s, Python loop vs generated C: {diff:.1e}; final pose "
          f"error {res.pose_error_angle[-1]:.1e} rad, {res.pose_error_translation[-1]:.1e} m "
          f"(initial {res.pose_error_angle[0]:.3f} rad, {res.pose_error_translation[0]:.4f} m)")


if __name__ == "__main__":
    main()
