"""Speed: generated C against the Pinocchio calls a user would otherwise make from Python.

A short version of the benchmarks in ``bench/`` (``symse3 bench`` runs the full ones), so that
the reproduction report carries the speed ratios measured on the machine that made it.
"""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from symse3 import codegen, se3, sim
from symse3.figures import _style
from symse3.report import Claim
from symse3.robot import mobile_manipulator

#: why this step runs with the machine to itself (symse3.figures.runs_alone)
ALONE = "its speed targets time our code against Pinocchio's"

CAPTION = """
The paper reports no timings. Ours: the comparison of bench/bench_se3.py and
bench/bench_dynamics.py, shorter: per-evaluation times of the generated C, timed in a C loop over
a batch (100,000 inputs for exp/log, 10,000 states for the dynamics), beside the same Pinocchio
calls from Python, one per input (pin.exp6(nu), pin.log6(g), pin.aba); and the wall time of a
closed-loop simulation of the mobile manipulator at 1 kHz with RK4 (one generated C call)
against real time. A speed-up here is (Pinocchio called from Python) / (generated C in a C
loop), the two timed alternately over 7 rounds, on the inputs of bench/bench_se3.py (rotation
angles uniform in [0, pi)); docs/benchmarks.md gives full runs and the native anchor
(Pinocchio's C++ called from C++). The machine's load moves these ratios by up to 2x.
"""

FIGURES = {
    "study_speed.png": (
        "Generated C against the same Pinocchio call from Python, time per evaluation as a ratio "
        "(bars, labelled), with the targets (red marks); the title gives the closed loop's speed "
        "against real time. Look for: every bar past its target; the ratios depend on the "
        "machine's load (see the report's header)."),
}


NUMBERS = {"speedup_SE3_exp": ("pin.exp6 from Python / generated C", "x"),
           "speedup_SE3_log": ("pin.log6 from Python / generated C", "x"),
           "speedup_forward_dynamics": ("pin.aba from Python / generated C", "x"),
           "simulation_real_time_factor": ("simulated time / wall time of the closed loop", "x"),
           "simulation_seconds": ("simulated time", "s")}
_TARGET = "no timings in the paper; the target of docs/benchmarks.md"
CLAIMS = [
    Claim("generated SE(3) exp: 10x the Pinocchio call from Python", _TARGET,
          key="speedup_SE3_exp", at_least=10.0, quick=False, kind="speed"),
    Claim("generated SE(3) log: 10x the Pinocchio call from Python", _TARGET,
          key="speedup_SE3_log", at_least=10.0, quick=False, kind="speed"),
    Claim("generated forward dynamics: 4x pin.aba from Python", _TARGET,
          key="speedup_forward_dynamics", at_least=4.0, quick=False, kind="speed"),
    Claim("the closed loop runs 100x faster than real time", _TARGET,
          key="simulation_real_time_factor", at_least=100.0, quick=False, kind="speed"),
]


def _median_call(fn, args_list, repeats: int = 5) -> float:
    """Median over repeats of the mean time of one call of fn over args_list."""
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for a in args_list:
            fn(*a)
        samples.append((time.perf_counter() - t0) / len(args_list))
    return float(np.median(samples))


def _twists(n: int, rng) -> np.ndarray:
    """(6, n) twists as bench/bench_se3.py draws them: angles uniform in [0, pi), random axes,
    translations uniform in [-1, 1]."""
    axes = rng.normal(size=(3, n))
    axes /= np.linalg.norm(axes, axis=0)
    return np.vstack([rng.uniform(0, np.pi, n) * axes, rng.uniform(-1, 1, (3, n))])


def _interleaved(c_function, c_inputs, n: int, pin_call, pin_args, rounds: int):
    """Medians over ``rounds`` of the C time per evaluation, of the Pinocchio call and of
    their ratio in each round: the two are timed alternately, so a change of the machine's load
    hits both alike (as bench/bench_se3.py does)."""
    c, p = [], []
    for _ in range(rounds):
        c.append(codegen.time_c(c_function, c_inputs, repeats=5) / n)
        p.append(_median_call(pin_call, pin_args, repeats=1))
    return float(np.median(c)), float(np.median(p)), float(np.median(np.divide(p, c)))


def _rows(quick: bool):
    rng = np.random.default_rng(0)
    n_se3, n_dyn = (10_000, 2_000) if quick else (100_000, 10_000)
    rounds = 3 if quick else 7
    xi = _twists(n_se3, rng)
    g = np.array(se3.exp.function().map(n_se3)(xi))
    calls = 500 if quick else 2000
    nus = [(np.ascontiguousarray(se3.to_pin(xi[:, i])),) for i in range(calls)]
    mats = [(np.ascontiguousarray(g[:, 4 * i:4 * i + 4]),) for i in range(calls)]
    yield ("SE(3) exp", *_interleaved(se3.exp.function().map(n_se3), [xi], n_se3, pin.exp6,
                                      nus, rounds), "pin.exp6(nu)")
    yield ("SE(3) log", *_interleaved(se3.log.function().map(n_se3), [g], n_se3, pin.log6,
                                      mats, rounds), "pin.log6(g)")

    robot = mobile_manipulator()
    model, data = robot.pin_model, robot.pin_model.createData()
    q = robot.random_configurations(n_dyn, rng=1)
    dq, tau = rng.normal(size=(n_dyn, robot.nq)), rng.normal(size=(n_dyn, robot.nq))
    fd = robot.function("forward_dynamics").map(n_dyn)
    args = [(model, data, q[i], dq[i], tau[i]) for i in range(min(calls, n_dyn))]
    yield ("forward dynamics (ABA)", *_interleaved(fd, [q.T, dq.T, tau.T], n_dyn, pin.aba, args,
                                                   rounds), "pin.aba")


def make(out: Path, quick: bool = False) -> list[Path]:
    """Measure, write ``study_speed.csv``, a bar chart and the key numbers."""
    rows = list(_rows(quick))
    # the paper setting, 6 s at 1 kHz; the median of 5 runs, as bench/bench_sim.py
    runs = [sim.simulate(duration=2.0 if quick else None) for _ in range(5)]
    result = sorted(runs, key=lambda r: r.wall_time)[2]
    table = out / "study_speed.csv"
    with table.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["operation", "generated C [us]", "Pinocchio call", "Pinocchio [us]",
                    "speed-up"])
        for name, c, p, ratio, ref in rows:
            w.writerow([name, f"{c * 1e6:.4g}", ref, f"{p * 1e6:.4g}", f"{ratio:.3g}"])
    numbers = {f"speedup_{name.split(' (')[0].replace(' ', '_').replace('(3)', '3')}": ratio
               for name, _, _, ratio, _ in rows}
    numbers["simulation_real_time_factor"] = result.real_time_factor
    numbers["simulation_seconds"] = float(result.times[-1] - result.times[0])
    summary = out / "study_speed.json"
    summary.write_text(json.dumps(numbers, indent=1))

    fig, ax = _style.plt.subplots(figsize=(8, 3.2))
    names = [f"{r[0]}\nvs {r[4]}" for r in rows]
    ratios = [r[3] for r in rows]
    bars = ax.barh(names, ratios, color="tab:blue", label="this run")
    ax.bar_label(bars, labels=[f"{x:.1f}x" for x in ratios], padding=3, fontsize=9)
    targets = [c.at_least for c in CLAIMS[: len(rows)]]
    ax.scatter(targets, range(len(rows)), marker="|", s=600, color="tab:red", zorder=3,
               label="target")
    ax.axvline(1.0, color="k", lw=0.8)
    ax.set_xscale("log")
    ax.set_xlim(0.8, 3 * max(ratios + targets))
    ax.set_xlabel("Pinocchio from Python / generated C, time per evaluation (above 1: C faster)")
    ax.set_title("Generated C against the same Pinocchio call from Python (median of 7 "
                 f"alternating rounds)\nclosed-loop simulation, 1 kHz: "
                 f"{result.real_time_factor:.0f}x faster than real time", fontsize=10)
    ax.legend(loc="lower right", fontsize=8)
    return [table, summary, *_style.save(fig, out, "study_speed")]
