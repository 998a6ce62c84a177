"""Cost of one IK pass over a 1,000-sample curve: generated C vs a Python loop with Pinocchio.

The curve is the nominal De Casteljau motion of Figure 7 (double geodesic, T = 6 s) sampled and
held with 1,000 intervals (eqs. 24-25). Two variants of the pass (symse3.ik, eqs. 21, 26):

* ``eq26``: eq. (26) as printed (explicit Euler) with the Moore-Penrose pseudoinverse, the
  pose-error feedback (K = 1) and the damping rule (inactive on this path);
* ``rk4+W+jl``: RK4 on each interval, W = diag(M(q)) and the joint-limit objective in the null
  space (k0 = 2): four Jacobians, mass-matrix diagonals and pseudoinverses per sample;
* ``fig7``: Figure 7's settings (as ``rk4+W+jl`` with the condition number's AD gradient
  instead), generated code only.

Measured side by side in one run:

* C: ``symse3.ik.pass_function`` (one mapaccum Function for the whole pass) generated and
  timed in a C loop (``codegen.time_c``);
* C from Python: the same compiled Function called once from Python (``casadi.external``);
* VM: the same Function in CasADi's virtual machine;
* Python + Pinocchio: the loop a user would otherwise write: per step
  ``pin.framesForwardKinematics`` and ``pin.computeFrameJacobian`` (LOCAL, reordered to
  (omega, v)), ``pin.log6`` for the error, ``numpy.linalg.pinv`` (``eq26``) or the weighted
  formula with ``pin.crba`` and the closed-form joint-limit gradient (``rk4+W+jl``).

The joint trajectories of both implementations are compared. Run:
``python bench/bench_ik.py [--quick]``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import _record  # bench/_record.py (the script's folder is on the path)
import numpy as np
import pinocchio as pin

from symse3 import casteljau, codegen, ik
from symse3.figures._robot_draw import INITIAL_Q, boundary_data
from symse3.robot import mobile_manipulator

_LABELS = {"eq26": "eq. (26) as printed (Euler, Moore–Penrose, feedback K = 1)",
           "rk4+W+jl": "+ RK4, W = diag(M), joint-limit objective",
           "fig7": "Figure 7's settings (condition-number objective)"}

SAMPLES = 1000
VARIANTS = {
    "eq26": dict(weights="identity", objective=None, integrator="euler", feedback_gain=1.0),
    "rk4+W+jl": dict(weights="inertia", objective="joint_limits", k0=2.0, integrator="rk4",
                     feedback_gain=1.0),
    # Figure 7's settings; no Pinocchio counterpart (it has no derivative of the Jacobian's
    # condition number)
    "fig7": dict(weights="inertia", objective="condition", k0=2.0, integrator="rk4",
                 feedback_gain=1.0),
}


def median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


class PinocchioIK:
    """The same pass as symse3.ik in numpy + Pinocchio (the reference implementation)."""

    def __init__(self, robot, settings: ik.Settings):
        self.robot, self.s = robot, settings
        self.model = robot.pin_model
        self.data = self.model.createData()
        self.fid = robot.pin_frame_id
        self.l = settings.length
        self.S = np.diag([1, 1, 1, 1 / self.l, 1 / self.l, 1 / self.l])
        self.C = np.diag([1, 1, 1, self.l**2, self.l**2, self.l**2])
        self.D2 = np.array([self.l**2 if j.kind == "prismatic" else 1.0
                            for j in robot.chain.joints])
        self.mid = 0.5 * (robot.lower + robot.upper)
        self.span = robot.upper - robot.lower

    def jacobian(self, q):
        J = pin.computeFrameJacobian(self.model, self.data, q, self.fid, pin.LOCAL)
        return np.vstack([J[3:], J[:3]])  # (v, omega) -> (omega, v)

    def rate(self, q, V):
        J = self.jacobian(q)
        if self.s.weights == "identity":
            w = np.ones(len(q))
        else:
            w = np.diag(pin.crba(self.model, self.data, q)).copy()
        A0 = (J / w) @ J.T
        An = self.S @ A0 @ self.S
        mean = np.trace(An) / 6
        mu = np.sqrt(max(np.linalg.det(An), 0.0)) / mean**3
        lam2 = self.s.damping**2 * max(0.0, 1 - (mu / self.s.mu0) ** 2) * mean
        if self.s.weights == "identity" and lam2 == 0.0:
            Jp = np.linalg.pinv(J)
        else:
            Jp = (J.T / w[:, None]) @ np.linalg.inv(A0 + lam2 * self.C)
        out = Jp @ V
        if self.s.objective == "joint_limits":
            grad = (q - self.mid) / self.span**2 / len(q)
            c = np.mean(self.D2 * w)
            z = -self.s.k0 * c * grad / w
            out = out + z - Jp @ (J @ z)
        return out

    def error(self, q, g_ref):
        pin.framesForwardKinematics(self.model, self.data, q)
        rel = pin.SE3(g_ref).actInv(self.data.oMf[self.fid])
        e = pin.log6(rel).vector
        return np.concatenate([e[3:], e[:3]])

    def run(self, q0, sampled):
        q = q0.copy()
        out = [q]
        K = self.s.feedback_gain
        for k in range(len(sampled.twists)):
            h = sampled.times[k + 1] - sampled.times[k]
            V = sampled.twists[k] - K * self.error(q, sampled.poses[k]) / h
            if self.s.integrator == "euler":
                q = q + h * self.rate(q, V)
            else:
                k1 = self.rate(q, V)
                k2 = self.rate(q + h / 2 * k1, V)
                k3 = self.rate(q + h / 2 * k2, V)
                k4 = self.rate(q + h * k3, V)
                q = q + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            out.append(q)
        return np.array(out)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    args = parser.parse_args(argv)
    repeats = 3 if args.quick else 11
    run = _record.Run("ik", "the Python loop's median time (Pinocchio + numpy) / the generated "
                      "C pass's", f"medians of {repeats} runs (Python loop and CasADi VM: "
                      f"{max(3, repeats // 3)})")
    robot = mobile_manipulator()
    g0, X0, gf, Xf, T = boundary_data(robot)
    curve = casteljau.cubic(g0, X0, gf, Xf, "double_geodesic", T)
    sampled = casteljau.sample_and_hold(curve, T / SAMPLES)
    assert len(sampled.twists) == SAMPLES
    poses = np.hstack(sampled.poses)
    h = np.diff(sampled.times).reshape(1, -1)
    rows = []
    for name, options in VARIANTS.items():
        settings = ik.Settings(**options)
        weighting, factors, gains = settings.checked(robot.nq)
        key = (robot, SAMPLES, settings.objective_key(), weighting, settings.integrator)
        f = ik.pass_function(*key)
        inputs = [INITIAL_Q, poses, sampled.twists.T, h, np.concatenate([gains, factors])]
        t0 = time.perf_counter()
        compiled = ik.compiled_pass(*key)
        t_build = time.perf_counter() - t0
        c_sec = codegen.time_c(f, inputs, repeats=repeats)
        cpy_sec = median_time(lambda c=compiled, x=inputs: c(*x), repeats)
        vm_sec = median_time(lambda f=f, x=inputs: f(*x), max(3, repeats // 3))
        py_sec = err = float("nan")
        if settings.objective in (None, "joint_limits"):
            ref = PinocchioIK(robot, settings)
            py_sec = median_time(lambda r=ref: r.run(INITIAL_Q, sampled), max(3, repeats // 3))
            q_c = np.array(compiled(*inputs)[0]).T
            err = float(np.abs(q_c - ref.run(INITIAL_Q, sampled)).max())
        track = ik.track(robot, sampled, INITIAL_Q, compiled=True, **options)
        step = ik.step_function(*key[:1], *key[2:])
        rows.append((name, step.n_instructions(), c_sec, cpy_sec, vm_sec, py_sec, err,
                     track.pose_error_translation.max(), t_build))

    print(f"One IK pass over {SAMPLES:,} samples (Figure 7's curve, dt = {T / SAMPLES:g} s, "
          f"nq = {robot.nq}; medians of {repeats} runs, Python/VM of {max(3, repeats // 3)})")
    head = (f"{'variant':<10} {'instr':>7} {'C [ms]':>8} {'C<-py [ms]':>10} {'VM [ms]':>8} "
            f"{'pin+py [ms]':>11} {'pin/C':>6} {'pin/C<-py':>9} {'|dq| C-pin':>10} "
            f"{'pose err':>9} {'build [s]':>9}")
    print(head)
    print("-" * len(head))
    for name, n, c, cpy, vm, py, err, perr, tb in rows:
        print(f"{name:<10} {n:>7d} {c * 1e3:>8.3f} {cpy * 1e3:>10.3f} {vm * 1e3:>8.1f} "
              f"{py * 1e3:>11.1f} {py / c:>6.0f} {py / cpy:>9.0f} {err:>10.1e} {perr:>9.1e} "
              f"{tb:>9.2f}")
    print("instr: CasADi SX instructions of one step; C: generated code timed in C; "
          "C<-py: the compiled pass called once from Python; VM: CasADi's virtual machine; "
          "pin+py: Python loop with Pinocchio + numpy; |dq| C-pin: largest joint difference "
          "of the two passes; pose err: largest EE position error of the pass (m); build: "
          "generate + compile (0 when cached).")

    def ms(x):
        return "—" if np.isnan(x) else f"{x * 1e3:.2f}" if x < 0.01 else f"{x * 1e3:.1f}"

    def ratio(a, b):
        return "—" if np.isnan(a) else f"{a / b:.0f}x"

    run.tables["main"] = _record.markdown(
        ["variant", "SX instructions / step", "generated C [ms]",
         "generated C called from Python [ms]", "CasADi VM [ms]",
         "Python loop, Pinocchio + numpy [ms]", "Python loop / C",
         "Python loop / C from Python", "joints, C vs Python", "pose error [m]"],
        [[_LABELS[name], f"{n:,}", ms(c), ms(cpy), ms(vm), ms(py), ratio(py, c),
          ratio(py, cpy), "—" if np.isnan(err) else f"{err:.1e}", f"{perr:.1e}"]
         for name, n, c, cpy, vm, py, err, perr, _ in rows])
    for name, n, c, _, _, py, _, _, _ in rows:
        run.numbers[f"{name} C ms"] = c * 1e3
        run.numbers[f"{name} instructions"] = n
        if not np.isnan(py):
            run.numbers[f"{name} ratio"] = py / c
    run.save(args.quick)


if __name__ == "__main__":
    main()
