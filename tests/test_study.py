"""The De Casteljau vs optimum study (ocp.study): reproducible cases, serial == parallel,
properties that must hold for every row."""

from __future__ import annotations

import concurrent.futures as cf
import csv

import numpy as np
import pytest

from symse3 import casteljau, se3, so3
from symse3.ocp import study


@pytest.fixture(scope="module")
def rows():
    return study.run(4, seed=11, workers=1, progress=False)


def test_cases_are_reproducible_and_in_range():
    a, b = study.sample_cases(30, seed=5), study.sample_cases(30, seed=5)
    assert all(np.array_equal(x["gf"], y["gf"]) and np.array_equal(x["X0"], y["X0"])
               for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[0]["gf"], study.sample_cases(1, seed=6)[0]["gf"])
    for c in a:
        rel = se3.inv(c["g0"]) @ c["gf"]
        assert abs(so3.angle(rel[:3, :3]) - c["angle"]) < 1e-9 and 0.05 <= c["angle"] <= 3.0
        assert abs(np.linalg.norm(rel[:3, 3]) - c["distance"]) < 1e-9 <= 2.0 - c["distance"]
        for s in study.STRUCTURES:  # both De Casteljau curves exist
            casteljau.cubic(c["g0"], c["X0"], c["gf"], c["Xf"], s, T=c["T"])
    assert {study._speed_class(c["speed"]) for c in a} == {"rest", "slow", "fast"}
    with pytest.raises(ValueError):
        study.sample_cases(0)


def test_parallel_run_equals_serial_run(rows):
    parallel = study.run(4, seed=11, workers=2, progress=False)
    with cf.ProcessPoolExecutor(max_workers=1) as pool:
        external = study.run(4, seed=11, executor=pool, progress=False)
    for r, p, e in zip(rows, parallel, external, strict=True):
        assert all(r[k] == p[k] == e[k] for k in study.COLUMNS)


def test_rows_satisfy_the_optimality_properties(rows):
    for r in rows:
        for s in study.STRUCTURES:
            assert r[f"J_{s}"] >= r["J_opt"] * (1 - 1e-9)
            assert abs(r[f"excess_{s}"] - (r[f"J_{s}"] / r["J_opt"] - 1)) < 1e-12
        # M_dg decouples: the double-geodesic De Casteljau translation is the optimal one
        assert r["pos_dev_double_geodesic"] < 1e-8
        if r["speed_class"] == "rest":  # rest-to-rest: collinear rotation, the dg cubic is optimal
            assert abs(r["excess_double_geodesic"]) < 1e-9


def test_csv_and_summary(rows, tmp_path):
    path = study.write_csv(rows, tmp_path / "study.csv")
    with path.open() as fh:
        table = list(csv.DictReader(fh))
    assert len(table) == len(rows) and float(table[2]["J_opt"]) == pytest.approx(rows[2]["J_opt"])
    s = study.summary(rows)
    assert s["cases"] == len(rows)
    assert s["double_geodesic: median excess"] <= s["double_geodesic: max excess"]
