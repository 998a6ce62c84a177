"""The workspace controller step in generated C vs the same controller in numpy + Pinocchio.

The complete controller of the mobile manipulator (Prop. 3's f_FF + f_PD on the measured end
effector, pulled back to the 9 joints; symse3.control.workspace_controller, W = diag(M(q)),
null-space posture and self-motion damping), measured side by side in one run:

* ours, generated C timed in a C loop by ``codegen.time_c``: one call (the same inputs
  repeated) and a batch of N different states (``f.map(N)``), per call;
* numpy + Pinocchio from Python, what a user would otherwise write: ``pin.framesForwardKinematics``
  (pose), ``pin.computeFrameJacobian``, ``pin.crba``, ``pin.rnea`` (bias), ``pin.forwardKinematics``
  + ``pin.getFrameAcceleration`` (Jdot dq), f_FF (eq. 18) and f_PD (eq. 19) in plain numpy,
  ``numpy.linalg.solve`` for the weighted pseudoinverse; one call per state from Python.

Both give the same torques (largest relative difference printed). Also the joint-space
controller of eq. (22) (generated C vs numpy + pin.crba + pin.rnea). Target: <= 3 us per call.

Run: ``python bench/bench_controller.py [--n 1000]``.
"""

from __future__ import annotations

import argparse
import timeit

import _record  # bench/_record.py (the script's folder is on the path)
import numpy as np
import pinocchio as pin

from symse3 import codegen, control, se3
from symse3.robot import mobile_manipulator

Q0 = np.array([0.0, 0.0, 0.0, 0.0, 0.6, -3.0, 0.3, 1.0, 0.2])
K1, K2, KD = 16 * np.eye(3), 16 * np.eye(3), 8 * np.eye(6)
W_FACTORS = np.ones(9)
K_NULL = np.r_[0.0, 0.0, np.ones(7)]
D_NULL = 2 * np.ones(9)
_PIN = np.r_[3:6, 0:3]  # Pinocchio's (v, omega) rows -> ours (omega, v)


# --- plain numpy SE(3) algebra (eq. 3) and the controller of Prop. 3 ---------------------------

def _hat(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _Ad(R, p):
    out = np.zeros((6, 6))
    out[:3, :3] = out[3:, 3:] = R
    out[3:, :3] = _hat(p) @ R
    return out


def _ad(X):
    out = np.zeros((6, 6))
    out[:3, :3] = out[3:, 3:] = _hat(X[:3])
    out[3:, :3] = _hat(X[3:])
    return out


def numpy_wrench(g, X, gr, Xr, dXr):
    """f_FF + f_PD (eqs. 18, 19) in numpy: gamma_e = gamma_r^-1 gamma, Y_r = Ad_{gamma_e^-1} X_r."""
    Rr, pr = gr[:3, :3], gr[:3, 3]
    Re, pe = Rr.T @ g[:3, :3], Rr.T @ (g[:3, 3] - pr)
    A = _Ad(Re.T, -Re.T @ pe)  # Ad of gamma_e^-1
    Yr = A @ Xr
    ff = -0.5 * (_ad(X) @ Yr + _ad(X).T @ Yr + _ad(Yr).T @ X) + A @ dXr
    S = 0.5 * (K1 @ Re - (K1 @ Re).T)
    eta = np.r_[S[2, 1], S[0, 2], S[1, 0], Re.T @ (K2 @ pe)]
    return ff - eta - KD @ (X - Yr)


class NumpyController:
    """The workspace controller with the dynamic pull-back, numpy + Pinocchio (see module doc)."""

    def __init__(self, robot, q_nominal=Q0):
        self.model, self.data, self.fid = robot.pin_model, robot.pin_model.createData(), \
            robot.pin_frame_id
        self.q_nominal = np.asarray(q_nominal, dtype=float)
        self.zero = np.zeros(robot.nq)
        assert self.model.nq == robot.nq  # no continuous joints: pin's q is ours

    def __call__(self, q, dq, gr, Xr, dXr):
        model, data, fid = self.model, self.data, self.fid
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL)[_PIN]
        pin.forwardKinematics(model, data, q, dq, self.zero)
        Jd = pin.getFrameAcceleration(model, data, fid, pin.LOCAL).vector[_PIN]
        g = pin.updateFramePlacement(model, data, fid).homogeneous
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        h = pin.rnea(model, data, q, dq, self.zero)
        X = J @ dq
        f = numpy_wrench(g, X, gr, Xr, dXr)
        w = W_FACTORS * np.diag(M)
        Y = J.T / w[:, None]
        Jp = np.linalg.solve(J @ Y, Y.T).T
        null = -K_NULL * (q - self.q_nominal) - D_NULL * (dq - Jp @ (J @ dq))
        a = _ad(X).T @ X + f - Jd
        ddq = Jp @ a + null - Jp @ (J @ null)
        return M @ ddq + h


class NumpyJointController:
    """Eq. (22) + PD: M(q) ddq_r + rnea(q, dq_r, 0) + Kp (q_r - q) + Kd (dq_r - dq)."""

    def __init__(self, robot):
        self.model, self.data = robot.pin_model, robot.pin_model.createData()
        self.zero = np.zeros(robot.nq)

    def __call__(self, q, dq, qr, dqr, ddqr, Kp, Kd):
        M = pin.crba(self.model, self.data, q)
        M = np.triu(M) + np.triu(M, 1).T
        return M @ ddqr + pin.rnea(self.model, self.data, q, dqr, self.zero) + Kp * (qr - q) \
            + Kd * (dqr - dq)


def _states(robot, n, rng):
    qs = Q0 + rng.normal(0, 0.15, (n, robot.nq))
    dqs = rng.normal(0, 0.5, (n, robot.nq))
    grs = [robot.fk(q) @ se3.exp(rng.normal(0, 0.05, 6)) for q in qs[: min(n, 50)]]
    grs = [grs[i % len(grs)] for i in range(n)]
    return qs, dqs, grs, rng.normal(0, 0.3, (n, 6)), rng.normal(0, 0.3, (n, 6))


def _median(fn, repeats=7):
    return float(np.median(timeit.repeat(fn, number=1, repeat=repeats)))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=1000, help="states in the batch (default 1000)")
    args = ap.parse_args(argv)
    n = args.n
    run = _record.Run("controller", "numpy + Pinocchio from Python per state / our generated C "
                      "per state of the batch", "medians of 21 (C) and 7 (Python) rounds")
    robot = mobile_manipulator()
    rng = np.random.default_rng(0)
    qs, dqs, grs, Xrs, dXrs = _states(robot, n, rng)
    ws = control.workspace_controller(robot, "dynamic", "inertia_diagonal")
    # the limit handling is computed but inactive (Limits.off(): no clipping, zero joint-limit
    # gain, zero damping), so that the torques equal the numpy controller's, which has none
    fixed = [K1, K2, KD, W_FACTORS, K_NULL, D_NULL, Q0,
             *control.Limits.off().vectors(robot).values()]
    one = [qs[0], dqs[0], grs[0], Xrs[0], dXrs[0], *fixed]
    batch = ws.map(n)
    tile = [np.tile(np.asarray(a).reshape(len(a), -1), (1, n)) for a in fixed]  # time_c: dense
    batch_in = [qs.T, dqs.T, np.hstack(grs), Xrs.T, dXrs.T, *tile]

    jc = control.joint_controller(robot)
    Kp, Kd = 100 * np.ones(9), 20 * np.ones(9)
    tmax = np.full(9, np.inf)
    j_one = [qs[0], dqs[0], qs[0] + 0.01, dqs[0], dXrs[0, :1].repeat(9), Kp, Kd, tmax]
    j_in = [qs.T, dqs.T, (qs + 0.01).T, dqs.T, rng.normal(size=(9, n)),
            np.tile(Kp[:, None], (1, n)), np.tile(Kd[:, None], (1, n)),
            np.tile(tmax[:, None], (1, n))]

    # same results (C vs numpy + Pinocchio)
    lib = codegen.build([ws, batch, jc, jc.map(n)], "bench_controller")
    npc, npj = NumpyController(robot), NumpyJointController(robot)
    tau_c = np.array(lib[batch.name()](*batch_in)[0]).T
    tau_np = np.array([npc(qs[i], dqs[i], grs[i], Xrs[i], dXrs[i]) for i in range(n)])
    err_ws = np.max(np.abs(tau_c - tau_np) / (1 + np.abs(tau_np).max(axis=1, keepdims=True)))
    tj_c = np.array(lib[jc.map(n).name()](*j_in)[0]).T
    tj_np = np.array([npj(qs[i], dqs[i], j_in[2][:, i], dqs[i], j_in[4][:, i], Kp, Kd)
                      for i in range(n)])
    err_j = np.max(np.abs(tj_c - tj_np) / (1 + np.abs(tj_np).max(axis=1, keepdims=True)))

    rows = []
    for name, f, f_one, f_batch, f_in, numpy_loop, err in (
        ("workspace (dynamic pull-back)", ws, one, batch, batch_in,
         lambda: [npc(qs[i], dqs[i], grs[i], Xrs[i], dXrs[i]) for i in range(n)], err_ws),
        ("joint (eq. 22 + PD)", jc, j_one, jc.map(n), j_in,
         lambda: [npj(qs[i], dqs[i], j_in[2][:, i], dqs[i], j_in[4][:, i], Kp, Kd)
                  for i in range(n)], err_j),
    ):
        c_one = codegen.time_c(f, f_one, inner=5000, repeats=21)
        c_batch = codegen.time_c(f_batch, f_in, inner=5, repeats=21) / n
        py = _median(numpy_loop) / n
        rows.append((name, f.n_instructions(), c_one, c_batch, py, err))

    print(f"Controller step of the mobile manipulator (9 joints), {n} states; medians of 21 "
          "(C) and 7 (Python) rounds")
    head = (f"{'controller':<31}{'instr':>7}{'C one [us]':>12}{'C batch [us]':>14}"
            f"{'numpy+pin [us]':>16}{'ratio':>8}{'max rel diff':>14}")
    print(head)
    print("-" * len(head))
    for name, instr, c1, cb, py, err in rows:
        print(f"{name:<31}{instr:>7d}{c1 * 1e6:>12.3f}{cb * 1e6:>14.3f}{py * 1e6:>16.1f}"
              f"{py / cb:>8.0f}{err:>14.1e}")
    print("C one: the same inputs repeated in a C loop; C batch: f.map(N) over N different states, "
          "per state; numpy+pin: one Python call per state; ratio = numpy+pin / C batch. "
          "Target: C <= 3 us per call.")
    run.tables["main"] = _record.markdown(
        ["controller", "SX instructions", "generated C, one state repeated [µs]",
         "generated C, batch [µs per state]", "numpy + Pinocchio from Python [µs]",
         "numpy + Pinocchio / C batch", "target", "largest relative difference"],
        [[name, f"{instr:,}", f"{c1 * 1e6:.2f}", f"{cb * 1e6:.2f}", f"{py * 1e6:.1f}",
          f"{py / cb:.0f}x", "C ≤ 3 µs", f"{err:.1e}"] for name, instr, c1, cb, py, err in rows])
    for name, _, c1, cb, py, _ in rows:
        key = name.split(" ")[0]
        run.numbers.update({f"{key} C us": c1 * 1e6, f"{key} C batch us": cb * 1e6,
                            f"{key} ratio": py / cb})
    run.save()


if __name__ == "__main__":
    main()
