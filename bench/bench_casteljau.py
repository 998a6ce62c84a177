"""Cost of evaluating a De Casteljau cubic on SE(3): generated C vs the naive scipy way.

For each structure, one evaluation of pose + body twist of a cubic (Section 3.2):

* generated C: ``Function('pt', [t], [pose, twist]).map(100000)`` compiled by symse3.codegen and
  timed in a C loop (``codegen.time_c``), divided by 100,000;
* CasADi VM: the curve's mapped Function called from Python, ``curve.evaluate(ts)`` (which
  returns the acceleration too, so it does more than the C row);
* scipy: the paper's unrolled formula ``g0 e^{tV01} e^{tV02(t)} e^{tV03(t)}`` with
  ``scipy.linalg.expm``/``logm`` per time (3x3 for the rotation and a Bezier curve for the
  position in the double-geodesic case), the twist by a central finite difference (two more
  poses); subsampled, it is slow;
* pin: the same with Pinocchio's closed-form exp6/log6 (exp3/log3), called from Python.

Run: ``python bench/bench_casteljau.py [--quick]``. Prints medians (microseconds per evaluation)
and ratios, and the agreement of the scipy values with ours.
"""

from __future__ import annotations

import argparse
import statistics
import time

import _record  # bench/_record.py (the script's folder is on the path)
import casadi as ca
import numpy as np
import pinocchio as pin
from scipy.linalg import expm, logm

from symse3 import casteljau, codegen, se3, so3

BATCH = 100_000


def data():
    rng = np.random.default_rng(3)
    g0 = se3.exp(rng.normal(size=6) * 0.6)
    gf = se3.exp(rng.normal(size=6) * 0.8)
    return g0, rng.normal(size=6), gf, rng.normal(size=6), 1.0


def hat6(x):
    return np.block([[so3.hat(x[:3]), x[3:, None]], [np.zeros((1, 4))]])


def _vee(V):
    """The twist of a 4x4 se(3) matrix, or the rotation vector of a 3x3 skew matrix."""
    return np.array([V[2, 1], V[0, 2], V[1, 0], *V[:3, 3:].ravel()])


# exp/log of twists (omega, v) and of rotation vectors, the naive way and Pinocchio's
SCIPY = (lambda x: expm(hat6(x)), lambda g: _vee(np.real(logm(g))),
         lambda w: expm(so3.hat(w)), lambda R: _vee(np.real(logm(R))))
PIN = (lambda x: pin.exp6(se3.to_pin(x)).homogeneous,
       lambda g: se3.from_pin(pin.log6(pin.SE3(g)).vector), pin.exp3, pin.log3)


def unrolled_pose(maps, structure, g0, X0, gf, Xf, T, t):
    """The paper's unrolled formula with the given ``(exp6, log6, exp3, log3)``."""
    exp6, log6, exp3, log3 = maps
    tau = t / T
    if structure == "screw":
        V01, V21 = X0 * T / 3, Xf * T / 3
        g1, g2 = g0 @ exp6(V01), gf @ exp6(-V21)
        V11 = log6(np.linalg.inv(g1) @ g2)
        V02 = log6(exp6((1 - tau) * V01) @ exp6(tau * V11))
        V12 = log6(exp6((1 - tau) * V11) @ exp6(tau * V21))
        V03 = log6(exp6((1 - tau) * V02) @ exp6(tau * V12))
        return g0 @ exp6(tau * V01) @ exp6(tau * V02) @ exp6(tau * V03)
    R0, Rf, p0, pf = g0[:3, :3], gf[:3, :3], g0[:3, 3], gf[:3, 3]
    w0, wf = X0[:3] * T / 3, Xf[:3] * T / 3
    R1, R2 = R0 @ exp3(w0), Rf @ exp3(-wf)
    w1 = log3(R1.T @ R2)
    W2 = log3(exp3((1 - tau) * w0) @ exp3(tau * w1))
    W2b = log3(exp3((1 - tau) * w1) @ exp3(tau * wf))
    W3 = log3(exp3((1 - tau) * W2) @ exp3(tau * W2b))
    ctrl = [p0, p0 + T * R0 @ X0[3:] / 3, pf - T * Rf @ Xf[3:] / 3, pf]
    b = [(1 - tau) ** 3, 3 * tau * (1 - tau) ** 2, 3 * tau**2 * (1 - tau), tau**3]
    g = np.eye(4)
    g[:3, :3] = R0 @ exp3(tau * w0) @ exp3(tau * W2) @ exp3(tau * W3)
    g[:3, 3] = sum(w * p for w, p in zip(b, ctrl, strict=True))
    return g


def pose_twist(maps, structure, args, t, h=1e-5):
    """Pose and body twist (by a central difference) of :func:`unrolled_pose`."""
    g = unrolled_pose(maps, structure, *args, t)
    dg = (unrolled_pose(maps, structure, *args, t + h)
          - unrolled_pose(maps, structure, *args, t - h)) / (2 * h)
    X = np.linalg.inv(g) @ dg
    return g, np.array([X[2, 1] - X[1, 2], X[0, 2] - X[2, 0], X[1, 0] - X[0, 1],
                        2 * X[0, 3], 2 * X[1, 3], 2 * X[2, 3]]) / 2


def median_time(fn, repeats):
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    args = parser.parse_args(argv)
    repeats = 3 if args.quick else 11
    n_scipy = 20 if args.quick else 100
    run = _record.Run("casteljau", "the reference's median time per evaluation from Python / "
                      "our generated C's per evaluation of the batch",
                      f"C and CasADi VM: medians of {repeats} batches of {BATCH:,} times; scipy "
                      f"and Pinocchio: medians of {n_scipy} single calls")
    bdata = data()
    ts = np.linspace(0.0, 1.0, BATCH)
    rows = []
    for structure in casteljau.STRUCTURES:
        t_build = time.perf_counter()
        curve = casteljau.cubic(*bdata[:4], structure, bdata[4])
        t_build = time.perf_counter() - t_build
        t = ca.SX.sym("t")
        pose, twist, _ = curve.function(t)
        pt = ca.Function(f"casteljau_pt_{structure}", [t], [pose, twist])
        c_sec = codegen.time_c(pt.map(BATCH), [ts.reshape(1, -1)], repeats=repeats) / BATCH

        curve.evaluate(ts)  # build the map before timing
        vm_sec = median_time(lambda c=curve: c.evaluate(ts), repeats) / BATCH

        sub = ts[1:-1:(BATCH // n_scipy)]
        timings, errors = {}, {}
        for name, maps in (("scipy", SCIPY), ("pin", PIN)):
            ref, per_call = [], []
            for t in sub:  # timed one call at a time: the median resists scheduler noise
                t0 = time.perf_counter()
                ref.append(pose_twist(maps, structure, bdata, t))
                per_call.append(time.perf_counter() - t0)
            timings[name] = statistics.median(per_call)
            errors[name] = (max(np.abs(g - curve.pose(t)).max()
                                for (g, _), t in zip(ref, sub, strict=True)),
                            max(np.abs(X - curve.twist(t)).max()
                                for (_, X), t in zip(ref, sub, strict=True)))
        rows.append((structure, pt.n_instructions(), c_sec, vm_sec, timings["scipy"],
                     timings["pin"], *errors["scipy"], t_build))

    print(f"De Casteljau cubic on SE(3): one evaluation of pose + body twist (C and CasADi VM: "
          f"median of {repeats} batches of {BATCH:,}; scipy, pin: median of {n_scipy} single "
          "calls)")
    head = (f"{'structure':<16} {'SX instr':>8} {'C [us]':>8} {'VM [us]':>8} {'scipy [us]':>11} "
            f"{'scipy/C':>8} {'pin [us]':>9} {'pin/C':>6} {'VM/C':>6} {'|dg| scipy':>11} "
            f"{'|dX| scipy':>11} {'build [s]':>9}")
    print(head)
    print("-" * len(head))
    for s, n, c, vm, sp, pn, eg, ex, tb in rows:
        print(f"{s:<16} {n:>8d} {c * 1e6:>8.3f} {vm * 1e6:>8.2f} {sp * 1e6:>11.0f} "
              f"{sp / c:>8.0f} {pn * 1e6:>9.0f} {pn / c:>6.0f} {vm / c:>6.1f} {eg:>11.1e} "
              f"{ex:>11.1e} {tb:>9.2f}")
    print("C: generated code timed in C; VM: CasADi's virtual machine from Python (map, "
          "curve.evaluate: pose, twist and acceleration); "
          "scipy: expm/logm per time, pin: Pinocchio exp6/log6 (exp3/log3) from Python, both "
          "with the twist by central differences (h = 1e-5); |dg|, |dX|: largest difference "
          "of the scipy pose and twist from ours; build: the cubic() call.")
    run.tables["main"] = _record.markdown(
        ["structure", "SX instructions", "generated C [µs]", "CasADi VM [µs]",
         "scipy `expm`/`logm` from Python [µs]", "Pinocchio `exp6`/`log6` from Python [µs]",
         "scipy / C", "Pinocchio / C", "target"],
        [[s.replace("_", " "), f"{n:,}", f"{c * 1e6:.2f}", f"{vm * 1e6:.1f}", f"{sp * 1e6:,.0f}",
          f"{pn * 1e6:,.0f}", f"{sp / c:,.0f}x", f"{pn / c:,.0f}x", "C ≤ 2 µs"]
         for s, n, c, vm, sp, pn, *_ in rows])
    for s, n, c, vm, sp, pn, eg, ex, _ in rows:
        name = s.replace("_", " ")
        run.numbers.update({f"{name} C us": c * 1e6, f"{name} instructions": n,
                            f"{name} Pinocchio ratio": pn / c, f"{name} scipy ratio": sp / c,
                            f"{name} VM us": vm * 1e6, f"{name} pose error": eg,
                            f"{name} twist error": ex})
    run.save(args.quick)

if __name__ == "__main__":
    main()
