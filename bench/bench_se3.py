"""Benchmark: generated C of the SE(3) exponential and logarithm vs Pinocchio from Python.

For ``se3.exp`` and ``se3.log`` this measures, in one run on the same random inputs (rotation
angles uniform in [0, pi), unit-size translations):

* the generated C of ``f.map(N)`` (N = 100,000), timed in a C loop by ``codegen.time_c`` after
  its warm-up (the first passes over fresh buffers pay page faults and a slow clock, up to 2x on
  this VM): what a user's C loop pays per evaluation in steady state;
* the same compiled map called from Python through casadi (numpy in, DM out);
* the generated C of ``f.map(1000)`` (inputs and outputs stay in the CPU cache), timed in a C loop:
  the arithmetic alone, without the memory traffic of 100,000 poses (17.6 MB for exp);
* the generated C of one evaluation, the same input repeated, timed in a C loop (no memory
  traffic, perfect branch prediction: the best case);
* ``pin.exp6`` / ``pin.log6`` called from Python once per pose with numpy input, as a user
  would (twists already in Pinocchio's (v, omega) order, poses as 4x4 arrays);
* our numpy front door ``se3.exp(xi)`` / ``se3.log(g)`` per call (input checks included), and
  on a batch of BATCH inputs in one call (``(n, 6)`` twists, ``(n, 4, 4)`` poses: one call of
  generated C, checks included).

The implementations are timed in interleaved rounds (so a change of machine load hits all of
them alike); the table gives medians over rounds, and the ratio column the median over rounds of
(Pinocchio per call) / (this row per evaluation). The results of the batch are checked against
Pinocchio before anything is timed.

Run: ``python bench/bench_se3.py`` (``--quick`` for fewer rounds).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import _record  # bench/_record.py (the script's folder is on the path)
import casadi as ca
import numpy as np
import pinocchio as pin

from symse3 import codegen, se3

N = 100_000
SMALL = 1_000  # a batch whose inputs and outputs stay in the CPU cache
BATCH = 10_000  # a batch for the numpy front door
#: targets: one numeric call at most this many seconds; a batch per element at least this many
#: times faster than pin per call
SINGLE_TARGET, BATCH_TARGET = 5e-6, 5.0


def random_twists(n: int, rng) -> np.ndarray:
    """(6, n) twists (omega, v): angles uniform in [0, pi), random axes, unit-size v."""
    axes = rng.normal(size=(3, n))
    axes /= np.linalg.norm(axes, axis=0)
    return np.vstack([rng.uniform(0, np.pi, n) * axes, rng.uniform(-1, 1, (3, n))])


def median_per_call(fun, count: int, repeats: int) -> float:
    """Median over ``repeats`` of (wall time of ``fun()``) / ``count``."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fun()
        times.append((time.perf_counter() - t0) / count)
    return statistics.median(times)


def measure(rounds: int, per_call: int, rng) -> dict[tuple[str, str], list[float]]:
    """Seconds per evaluation of every implementation, one sample per round. The rounds
    interleave the implementations, so a change of machine load hits all of them alike."""
    xis = random_twists(N, rng)
    exp_f, log_f = se3.exp.function(), se3.log.function()
    exp_map, log_map = exp_f.map(N), log_f.map(N)
    exp_small, log_small = exp_f.map(SMALL), log_f.map(SMALL)  # fits in cache
    lib = codegen.build([exp_map, log_map, exp_f, log_f], "bench_se3")
    poses = lib[exp_map.name()](xis).full()  # (4, 4N), pose k in columns 4k..4k+3
    pose_list = [np.ascontiguousarray(poses[:, 4 * k:4 * k + 4]) for k in range(per_call)]
    nu_list = [np.ascontiguousarray(se3.to_pin(xis[:, k])) for k in range(per_call)]
    few = per_call
    xi_rows = np.ascontiguousarray(xis[:, :BATCH].T)  # (BATCH, 6)
    pose_rows = np.ascontiguousarray(poses[:, :4 * BATCH].reshape(4, BATCH, 4).transpose(1, 0, 2))
    se3.exp(xi_rows), se3.log(pose_rows)  # compiled on first use, outside the timing

    # the batch computes what Pinocchio computes
    logs = lib[log_map.name()](poses).full()
    for k in range(0, N, N // 50):
        g = poses[:, 4 * k:4 * k + 4]
        assert np.max(np.abs(g - pin.exp6(se3.to_pin(xis[:, k])).homogeneous)) < 1e-12
        assert np.max(np.abs(se3.to_pin(logs[:, k]) - pin.log6(g).vector)) < 1e-9

    X, P = ca.DM(xis), ca.DM(poses)
    exp_c, log_c = lib[exp_map.name()], lib[log_map.name()]
    impls = {
        ("exp", f"generated C, map({N}), C loop"):
            lambda: codegen.time_c(exp_map, [X], inner=1, repeats=5) / N,
        ("exp", f"generated C, map({N}), called from Python"):
            lambda: median_per_call(lambda: exp_c(X), N, 3),
        ("exp", f"generated C, map({SMALL}) (in cache), C loop"):
            lambda: codegen.time_c(exp_small, [X[:, :SMALL]], inner=N // SMALL,
                                   repeats=5) / SMALL,
        ("exp", "generated C, one input repeated, C loop"):
            lambda: codegen.time_c(exp_f, [X[:, 0]], inner=10_000, repeats=5),
        ("exp", "pin.exp6 from Python, per call (numpy input)"):
            lambda: median_per_call(lambda: [pin.exp6(nu) for nu in nu_list], per_call, 3),
        ("exp", "symse3 se3.exp from Python, per call (numpy input)"):
            lambda: median_per_call(lambda: [se3.exp(xis[:, k]) for k in range(few)], few, 3),
        ("exp", f"symse3 se3.exp from Python, a batch ({BATCH:,}, 6) in one call"):
            lambda: median_per_call(lambda: se3.exp(xi_rows), BATCH, 3),
        ("log", f"generated C, map({N}), C loop"):
            lambda: codegen.time_c(log_map, [P], inner=1, repeats=5) / N,
        ("log", f"generated C, map({N}), called from Python"):
            lambda: median_per_call(lambda: log_c(P), N, 3),
        ("log", f"generated C, map({SMALL}) (in cache), C loop"):
            lambda: codegen.time_c(log_small, [P[:, :4 * SMALL]], inner=N // SMALL,
                                   repeats=5) / SMALL,
        ("log", "generated C, one input repeated, C loop"):
            lambda: codegen.time_c(log_f, [P[:, :4]], inner=10_000, repeats=5),
        ("log", "pin.log6 from Python, per call (numpy input)"):
            lambda: median_per_call(lambda: [pin.log6(g) for g in pose_list], per_call, 3),
        ("log", "symse3 se3.log from Python, per call (numpy input)"):
            lambda: median_per_call(lambda: [se3.log(g) for g in pose_list[:few]], few, 3),
        ("log", f"symse3 se3.log from Python, a batch ({BATCH:,}, 4, 4) in one call"):
            lambda: median_per_call(lambda: se3.log(pose_rows), BATCH, 3),
    }
    samples: dict[tuple[str, str], list[float]] = {key: [] for key in impls}
    for _ in range(rounds):
        for key, sample in impls.items():
            samples[key].append(sample())
    return samples


def _target(op: str, name: str) -> str:
    if name == f"generated C, map({N}), C loop":
        return "≥ 10x"
    if "per call" in name and name.startswith("symse3"):
        return f"≤ {SINGLE_TARGET * 1e6:.0f} µs"
    return f"≥ {BATCH_TARGET:.0f}x" if "a batch" in name else ""


def _time(seconds: float) -> str:
    return f"{seconds * 1e9:,.1f} ns" if seconds < 1e-6 else f"{seconds * 1e6:,.2f} µs"


def table(samples) -> str:
    """Medians over rounds; the ratio is the median over rounds of (pin / this, same round)."""
    ref = {op: samples[key] for key in samples for op in [key[0]] if key[1].startswith("pin.")}
    rows = []
    for (op, name), times in samples.items():
        ratio = statistics.median(p / t for p, t in zip(ref[op], times, strict=True))
        shown = name.replace("pin.exp6", "`pin.exp6`").replace("pin.log6", "`pin.log6`")
        shown = shown.replace("symse3 se3.", "`symse3.se3.").replace(" from Python", "` from "
                              "Python") if shown.startswith("symse3") else shown
        rows.append([op, shown.replace(f"map({N})", f"`map({N})`").replace(
            f"map({SMALL})", f"`map({SMALL})`"), _time(statistics.median(times)),
            f"{ratio:.3g}x", _target(op, name)])
    return _record.markdown(["op", "implementation", "per evaluation", "`pin` call / this",
                             "target"], rows, right_from=2)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer rounds")
    args = parser.parse_args(argv)
    rounds, per_call = (3, 5_000) if args.quick else (9, 20_000)
    load = os.getloadavg()[0]
    run = _record.Run("se3", "Pinocchio's call from Python per evaluation / this row's, per "
                      "round, median over the rounds", f"medians of {rounds} interleaved rounds")
    samples = measure(rounds, per_call, np.random.default_rng(0))
    run.tables["main"] = table(samples)
    print(f"SE(3) exp/log, {N:,} random inputs, medians of {rounds} interleaved rounds "
          f"(casadi {ca.__version__}, pinocchio {pin.__version__}, {os.cpu_count()} CPUs, "
          f"load average {load:.1f} -> {os.getloadavg()[0]:.1f})")
    print(table(samples))
    for op in ("exp", "log"):
        c = samples[(op, f"generated C, map({N}), C loop")]
        p = next(v for k, v in samples.items() if k[0] == op and k[1].startswith("pin."))
        ratio = statistics.median(a / b for a, b in zip(p, c, strict=True))
        verdict = "meets" if ratio >= 10 else "MISSES"
        print(f"{op}: generated C (batch of {N:,}, C loop) is {ratio:.1f}x faster per evaluation "
              f"than pin.{op}6 called from Python ({verdict} the 10x target)")
        single = statistics.median(samples[(op, f"symse3 se3.{op} from Python, per call "
                                                "(numpy input)")])
        verdict = "meets" if single <= SINGLE_TARGET else "MISSES"
        print(f"{op}: one numeric se3.{op} call takes {single * 1e6:.2f} us ({verdict} the "
              f"{SINGLE_TARGET * 1e6:.0f} us target)")
        batch = next(v for k, v in samples.items() if k[0] == op and "a batch" in k[1])
        ratio = statistics.median(a / b for a, b in zip(p, batch, strict=True))
        verdict = "meets" if ratio >= BATCH_TARGET else "MISSES"
        print(f"{op}: se3.{op} on a batch of {BATCH:,} is {ratio:.1f}x faster per element than "
              f"pin.{op}6 per call from Python ({verdict} the {BATCH_TARGET:.0f}x target)")
        run.numbers[f"{op} C loop ratio"] = statistics.median(
            a / b for a, b in zip(p, c, strict=True))
        run.numbers[f"{op} C loop ns"] = statistics.median(c) * 1e9
        run.numbers[f"{op} single call us"] = single * 1e6
        run.numbers[f"{op} batch ratio"] = ratio
    run.save(args.quick)


if __name__ == "__main__":
    main()
