"""Generated-C rigid-body dynamics of the mobile manipulator vs Pinocchio called from Python.

For forward dynamics (ABA), the mass matrix (CRBA), inverse dynamics (RNEA) and the body Jacobian
of the 9-joint Puma 560 on the Nomad XR4000 base, measured side by side in one run:

* ours: the symbolic Function mapped over a batch of N states (``f.map(N)``), generated to C and
  timed in a C loop by ``codegen.time_c``; reported per sample. Also one call (same state
  repeated, C loop) and one call of the SX Function from Python (CasADi's virtual machine);
* Pinocchio: ``pin.aba`` / ``pin.crba`` / ``pin.rnea`` / ``pin.computeFrameJacobian`` called from
  Python once per state, over the same states, as a user of the ``pin`` wheel would.

The ratio is Pinocchio's median per call over ours per sample (target >= 4 for ABA). The last
column is the largest relative error of the generated C against Pinocchio on all N states.

Run: ``python bench/bench_dynamics.py [--n 10000]``.
"""

from __future__ import annotations

import argparse
import time
import timeit

import _record  # bench/_record.py (the script's folder is on the path)
import numpy as np
import pinocchio as pin

from symse3 import codegen, se3
from symse3.robot import mobile_manipulator

_LABELS = {"forward_dynamics": "forward dynamics", "mass_matrix": "mass matrix",
           "inverse_dynamics": "inverse dynamics", "jacobian": "body Jacobian"}


def _pin_calls(robot):
    model, data, fid = robot.pin_model, robot.pin_model.createData(), robot.pin_frame_id
    return {
        "forward_dynamics": ("pin.aba", lambda q, dq, x: pin.aba(model, data, q, dq, x)),
        "mass_matrix": ("pin.crba", lambda q, dq, x: pin.crba(model, data, q)),
        "inverse_dynamics": ("pin.rnea", lambda q, dq, x: pin.rnea(model, data, q, dq, x)),
        "jacobian": ("pin.computeFrameJacobian",
                     lambda q, dq, x: pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL)),
    }


def _as_ours(name, value):
    """Pinocchio's result in our conventions: symmetric M, (omega, v) Jacobian rows."""
    value = np.array(value)
    if name == "mass_matrix":
        return np.triu(value) + np.triu(value, 1).T
    if name == "jacobian":
        return se3.from_pin(value)
    return value


def _median_per_call(fn, args, repeats=7):
    """Median over repeats of the mean time per call over all the argument tuples."""
    def loop():
        for a in args:
            fn(*a)
    return float(np.median(timeit.repeat(loop, number=1, repeat=repeats))) / len(args)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=10000, help="batch size (default 10000)")
    parser.add_argument("--repeats", type=int, default=21)
    args = parser.parse_args(argv)
    N = args.n

    run = _record.Run("dynamics", "Pinocchio's median time per call from Python / our "
                      "generated C's per sample of the batch",
                      f"medians of {args.repeats} C-loop repeats; Pinocchio: the median over "
                      f"the {N:,} states")
    robot = mobile_manipulator()
    rng = np.random.default_rng(0)
    q = robot.random_configurations(N, rng)
    dq = rng.normal(0.0, 1.0, (N, robot.nq))
    ddq = rng.normal(0.0, 1.0, (N, robot.nq))
    tau = rng.normal(0.0, 20.0, (N, robot.nq))
    third = {"forward_dynamics": tau, "inverse_dynamics": ddq}
    inputs = {"forward_dynamics": 3, "mass_matrix": 1, "inverse_dynamics": 3, "jacobian": 1}
    print(f"{robot!r}; batch N = {N}; pinocchio {pin.__version__}; C: "
          f"{codegen.find_compiler()} {' '.join(codegen.compile_flags(codegen.find_compiler()))}")

    rows = []
    for name, (pin_name, pin_fn) in _pin_calls(robot).items():
        f = robot.function(name)
        k = inputs[name]
        data = [q, dq, third.get(name, dq)][:k]
        batch = f.map(N)
        t0 = time.perf_counter()
        lib = codegen.build([batch], batch.name())
        build_s = time.perf_counter() - t0
        ours_batch = codegen.time_c(batch, [a.T for a in data], repeats=args.repeats) / N
        ours_single = codegen.time_c(f, [a[0] for a in data], inner=1000, repeats=args.repeats)
        vm_args = [tuple(a[i] for a in data) for i in range(min(N, 2000))]
        ours_vm = _median_per_call(f, vm_args)

        pin_args = [(q[i], dq[i], third.get(name, dq)[i]) for i in range(N)]
        pin_time = _median_per_call(pin_fn, pin_args)

        out = np.asarray(lib[batch.name()](*[a.T for a in data]))
        rs, cs = f.size1_out(0), f.size2_out(0)
        ours_all = out.reshape(rs, cs, N, order="F").transpose(2, 0, 1)
        err = 0.0
        for i, a in enumerate(pin_args):
            ref = _as_ours(name, pin_fn(*a)).reshape(rs, cs)
            err = max(err, np.max(np.abs(ours_all[i] - ref)) / max(np.max(np.abs(ref)), 1.0))
        rows.append((name, pin_name, f.n_instructions(), build_s, ours_batch, ours_single,
                     ours_vm, pin_time, err))

    head = (f"{'quantity':<18} {'reference':<26} {'SX ops':>6} {'build s':>7} "
            f"{'C batch us':>10} {'C 1 call':>9} {'SX VM us':>9} {'pin us':>7} "
            f"{'ratio':>6} {'max rel err':>11}")
    print(head)
    print("-" * len(head))
    for name, pin_name, ops, build_s, ob, os_, ovm, pt, err in rows:
        print(f"{name:<18} {pin_name:<26} {ops:>6d} {build_s:>7.1f} {ob * 1e6:>10.3f} "
              f"{os_ * 1e6:>9.3f} {ovm * 1e6:>9.2f} {pt * 1e6:>7.2f} {pt / ob:>6.1f} "
              f"{err:>11.2e}")
    print("ratio = Pinocchio from Python per call / our generated C per sample of the batch; "
          "'build s' includes the C compile unless cached.")
    run.tables["main"] = _record.markdown(
        ["quantity", "SX ops", "generated C, batch [µs]", "generated C, one call [µs]",
         "CasADi VM [µs]", "compared with", "Pinocchio from Python [µs]", "ratio", "target",
         "largest relative error"],
        [[_LABELS[name], f"{ops:,}", f"{ob * 1e6:.2f}", f"{os_ * 1e6:.2f}", f"{ovm * 1e6:.1f}",
          f"`{pin_name}`", f"{pt * 1e6:.2f}", f"{pt / ob:.3g}x",
          "≥ 4x" if name == "forward_dynamics" else "", f"{err:.1e}"]
         for name, pin_name, ops, _, ob, os_, ovm, pt, err in rows])
    for name, _, _, _, ob, _, _, pt, _ in rows:
        run.numbers[f"{_LABELS[name]} ratio"] = pt / ob
        run.numbers[f"{_LABELS[name]} C batch us"] = ob * 1e6
    run.save()


if __name__ == "__main__":
    main()
