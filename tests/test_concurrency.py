"""Every public entry point that runs CasADi or generated C, called from 4 threads at once,
returns bit for bit what a serial call returns; the studies give their serial rows on a thread
pool and on a Dask cluster whose worker runs 4 threads (Dask's default is threads too).

Before the fix: a shared ``CFunction`` (one set of work arrays) gave wrong simulations and heap
corruption, a shared IPOPT instance crashed, and a ``Curve`` changed its evaluation path after
5000 points (other bits, depending on what other threads had evaluated).
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import threading

import numpy as np
import pytest

from symse3 import casteljau, codegen, ik, se3, sim, so3
from symse3 import metric as _metric
from symse3.ocp import study as ocp_study
from symse3.ocp.spline import solve_spline, solve_spline_through
from symse3.robot import mobile_manipulator

THREADS = 4


@pytest.fixture(scope="module")
def robot():
    return mobile_manipulator()


def _equal(a, b) -> bool:
    """Bit-for-bit equality of nested results (arrays, numbers, strings, dicts, dataclasses)."""
    if dataclasses.is_dataclass(a):
        return _equal(dataclasses.asdict(a), dataclasses.asdict(b))
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, (str, bool, type(None))):
        return a == b
    return np.array_equal(np.asarray(a), np.asarray(b))


def _same_from_threads(fn, repetitions: int = 16):
    """fn(i) from THREADS threads, `repetitions` calls in all, each equal to the serial fn(i)."""
    serial = [fn(i) for i in range(repetitions)]
    with cf.ThreadPoolExecutor(THREADS) as pool:
        threaded = list(pool.map(fn, range(repetitions)))
    bad = [i for i in range(repetitions) if not _equal(serial[i], threaded[i])]
    assert not bad, f"calls {bad} of {repetitions} differ from the serial result"


def _without(result, *names):
    return {k: v for k, v in dataclasses.asdict(result).items() if k not in names}


def test_simulate(robot):
    """The generated-C closed loop (the case that corrupted the heap): 4 threads x 32 runs."""
    def run(i):
        res = sim.simulate(robot, controller="workspace-pinv", duration=0.2)
        return _without(res, "wall_time", "ik")

    _same_from_threads(run, 32)


def test_ik_track_compiled(robot):
    curve = sim.paper_reference(robot)
    _same_from_threads(lambda i: _without(
        ik.track(robot, curve, sim.PAPER_Q0, 0.01, compiled=True), "settings"))


def test_solve_spline_and_solve_spline_through():
    rng = np.random.default_rng(3)
    goals = [se3.exp(np.r_[rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)]) for _ in range(4)]

    def solve(i):
        g = goals[i % 4]
        if i % 2:
            res = solve_spline(np.eye(4), np.zeros(6), g, np.zeros(6), N=12)
        else:
            mid = g @ se3.exp([0.1, 0, 0, 0, 0.2, 0])
            res = solve_spline_through([np.eye(4), mid, g], [0.0, 0.5, 1.0], np.zeros(6),
                                       np.zeros(6), N=6)
        stats = {k: v for k, v in res.stats.items() if k not in ("wall_time", "build_time")}
        return [res.poses, res.twists, res.accelerations, res.cost, stats]

    _same_from_threads(solve)


def test_robot_methods(robot):
    qs = robot.random_configurations(16, rng=2)

    def evaluate(i):
        q = qs[i % len(qs)]
        return [robot.fk(q), robot.jacobian(q), robot.jacobian_dot_times_qdot(q, q),
                robot.mass_matrix(q), robot.bias(q, q), robot.gravity(q),
                robot.inverse_dynamics(q, q, q), robot.forward_dynamics(q, q, q),
                robot.kinetic_energy(q, q), robot.frame_pose(q, "puma_dh3")]

    _same_from_threads(evaluate, 64)


def test_group_and_metric_front_doors():
    rng = np.random.default_rng(4)
    xis = rng.normal(size=(64, 6))
    metric = _metric.Metric(np.diag([1.0, 2.0, 3.0, 1.0, 1.0, 2.0]))

    def evaluate(i):
        xi = xis[i]
        g = se3.exp(xi)
        return [g, se3.log(g), se3.right_jacobian(xi), se3.right_jacobian_inv(xi), se3.Ad(g),
                so3.log(g[:3, :3]), so3.right_jacobian(xi[:3]),
                metric.connection(xi, xis[i - 1]), metric.euler_poincare(xi, xis[i - 2]),
                metric.geodesic(np.eye(4), xi, np.array([0.5, 1.0]))]

    _same_from_threads(evaluate, 64)


def test_curve_evaluation_does_not_depend_on_history_or_threads(robot):
    """A Curve shared by threads; past 5000 points in all it used to change evaluation path."""
    curve = sim.paper_reference(robot)
    times = np.linspace(0.0, 6.0, 200)
    first = curve.evaluate(times)
    for _ in range(30):  # 6000 more points on the same curve
        assert _equal(curve.evaluate(times), first)
    spline = casteljau.spline([np.eye(4), se3.exp([0, 0, 1, 1, 0, 0]),
                               se3.exp([0, 1, 1, 2, 0, 0])], np.zeros((3, 6)), [0, 1, 2],
                              "screw")
    _same_from_threads(lambda i: [curve.evaluate(times), curve.pose(times[i]),
                                  spline.evaluate(times / 3)])


def test_codegen_build_from_threads_at_once(tmp_path):
    """Threads that build and load the same new library at the same moment all get it (each
    round in a new folder, the threads released together)."""
    f = se3.log.function().map(3)
    xs = np.hstack([se3.exp([0.1 * k, 0.2, -0.3, 1.0, 0.0, k]) for k in range(3)])
    expected = codegen.build([f], "threads_at_once", directory=tmp_path / "serial")[f.name()](
        xs).full()
    for round_ in range(4):
        folder = tmp_path / f"round{round_}"
        start = threading.Barrier(THREADS)

        def build(i, folder=folder, start=start):
            start.wait(timeout=60)
            lib = codegen.build([f], "threads_at_once", directory=folder)
            return lib[f.name()](xs).full()

        with cf.ThreadPoolExecutor(THREADS) as pool:
            results = list(pool.map(build, range(THREADS)))
        assert all(np.array_equal(r, expected) for r in results)
        assert not [p.name for p in folder.iterdir() if p.name.endswith(".tmp")]


def test_cfunction_from_threads(tmp_path):
    """One CFunction (the ctypes runner of the simulator) called from 4 threads at once."""
    f = se3.exp.function().map(2000)
    lib = codegen.build([f], "cfunction_threads", directory=tmp_path)
    c = sim.CFunction(lib.library, f)
    xis = [np.random.default_rng(i).normal(size=(6, 2000)) for i in range(32)]
    _same_from_threads(lambda i: c(xis[i]), 32)
    np.testing.assert_allclose(c(xis[0])[0], np.array(f(xis[0])), rtol=0, atol=1e-14)


# ----------------------------------------------------------------------------- the studies

def _ocp_rows(rows):
    return [{k: v for k, v in r.items() if k != "seconds"} for r in rows]


def _control_rows(rows):
    return [{k: v for k, v in r.items() if not k.endswith("_wall_s")} for r in rows]


@pytest.fixture(scope="module")
def dask_executor():
    """A Dask cluster of one worker process with 4 threads, as a concurrent.futures executor."""
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=THREADS, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        yield client.get_executor()


def test_ocp_study_on_threads_and_dask(dask_executor):
    serial = _ocp_rows(ocp_study.run(8, seed=5, workers=1, N=12, progress=False))
    with cf.ThreadPoolExecutor(THREADS) as pool:
        threaded = _ocp_rows(ocp_study.run(8, seed=5, executor=pool, N=12, progress=False))
    dask = _ocp_rows(ocp_study.run(8, seed=5, executor=dask_executor, N=12, progress=False))
    assert _equal(threaded, serial)
    assert _equal(dask, serial)


def test_control_study_on_threads_and_dask(dask_executor):
    """Runs of the quick study (Fig. 2 reference, 1 s each) in generated C: the three
    controllers on the reference, without and with drift."""
    from symse3.figures import study_control

    combos = [c for c in study_control.combinations(quick=True)
              if c[1] == "on_reference" and c[2] in ("none", "drift")]
    serial = _control_rows(study_control.runs(quick=True, compiled=True, combos=combos))
    with cf.ThreadPoolExecutor(THREADS) as pool:
        threaded = _control_rows(study_control.runs(quick=True, compiled=True, combos=combos,
                                                    executor=pool))
    dask = _control_rows(study_control.runs(quick=True, compiled=True, combos=combos,
                                            executor=dask_executor))
    assert len(serial) == 6
    assert _equal(threaded, serial)
    assert _equal(dask, serial)
