"""The De Casteljau + IK vs robot OCP study (ocp.robot_study): reproducible reachable tasks,
properties every row must have, and the same rows serially and on a Dask cluster."""

from __future__ import annotations

import math

import numpy as np
import pytest

from symse3 import se3
from symse3.ocp import robot_study
from symse3.robot import mobile_manipulator

N_GRID = 12  # a coarse grid keeps the solves short; the study itself uses 40


@pytest.fixture(scope="module")
def rows():
    return robot_study.run(3, seed=7, workers=1, N=N_GRID, progress=False)


def _comparable(rows):
    return [{k: v for k, v in r.items() if not k.endswith("seconds")} for r in rows]


def _same(a, b) -> bool:
    return all(set(x) == set(y) and all(
        x[k] == y[k] or (isinstance(x[k], float) and math.isnan(x[k]) and math.isnan(y[k]))
        for k in x) for x, y in zip(a, b, strict=True))


def test_tasks_are_reproducible_and_reachable():
    robot = mobile_manipulator()
    a, b = robot_study.sample_tasks(5, seed=3), robot_study.sample_tasks(5, seed=3)
    for x, y in zip(a, b, strict=True):
        assert np.array_equal(x["q0"], y["q0"]) and np.array_equal(x["gf"], y["gf"])
        assert np.all(x["q0"] >= robot.lower) and np.all(x["q0"] <= robot.upper)
        assert np.abs(robot.fk(x["qf"]) - x["gf"]).max() < 1e-12     # reachable by construction
        assert 3.0 <= x["T"] <= 8.0 and x["angle"] <= 3.0
        rel = se3.inv(robot.fk(x["q0"])) @ x["gf"]
        assert abs(np.linalg.norm(rel[:3, 3]) - x["distance"]) < 1e-12
    with pytest.raises(ValueError):
        robot_study.sample_tasks(0)


def test_rows_hold_the_study_properties(rows):
    summary = robot_study.summary(rows)
    assert summary["tasks"] == 3 and summary["ocp solved"] >= 2
    for r in rows:
        if r["ocp_status"] != "Solve_Succeeded":
            continue
        # the OCP holds every limit along its trajectory; J of both curves with the same metric
        assert max(r["ocp_position_excess"], r["ocp_velocity_excess"],
                   r["ocp_torque_excess"]) < 1e-6
        for s in ("double_geodesic", "screw"):
            assert abs(r[f"excess_{s}"] - (r[f"J_{s}"] / r["J_ocp"] - 1)) < 1e-12
            # De Casteljau is cheaper than the OCP only if it leaves the limits
            if r[f"excess_{s}"] < -1e-6:
                assert max(r[f"{s}_position_excess"], r[f"{s}_velocity_excess"],
                           r[f"{s}_torque_excess"]) > 0


def test_dask_cluster_gives_the_serial_rows(rows):
    """Two worker processes of a dask.distributed LocalCluster, through its
    concurrent.futures executor: the same rows as the serial run (times aside)."""
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        remote = robot_study.run(3, seed=7, executor=client.get_executor(), N=N_GRID,
                                 progress=False)
    assert _same(_comparable(remote), _comparable(rows))
