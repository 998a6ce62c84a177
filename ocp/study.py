"""How far are the closed-form De Casteljau curves (paper Section 3.2) from the optimum of the
acceleration cost (Section 3.1)? A study over random boundary conditions.

For each case (fixed seed): relative rotation angles from 0.05 rad to 3.0 rad (near pi),
translations from 0 to 2 m, boundary speeds from rest-to-rest to fast; T = 1 s. We compute J of
the optimum (:func:`symse3.ocp.solve_spline`, N = 64) and of both De Casteljau cubics (double
geodesic and screw, :func:`symse3.ocp.acceleration_cost` with the same metric), the relative
excess cost ``J_dc / J_opt - 1`` and the largest pose deviation from the optimum along the
curve (rotation angle and translation). Cases run in parallel through any ``concurrent.futures``
executor (processes by default; ``dask.distributed.Client.get_executor()`` for a cluster); the
results do not depend on how they were run.

>>> cases = sample_cases(2, seed=1)
>>> sorted(cases[0])[:4]
['T', 'X0', 'Xf', 'angle']
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import os
import time
from pathlib import Path

import numpy as np

from symse3 import casteljau, se3, so3
from symse3 import metric as _metric
from symse3.ocp.cost import acceleration_cost
from symse3.ocp.spline import solve_spline

__all__ = ["sample_cases", "run_case", "run", "run_all", "write_csv", "summary", "STRUCTURES",
           "COLUMNS"]

STRUCTURES = ("double_geodesic", "screw")

#: Columns of the study table (one row per case).
COLUMNS = ["case", "angle", "distance", "speed", "speed_class", "J_opt", "iterations",
           "J_double_geodesic", "excess_double_geodesic", "rot_dev_double_geodesic",
           "pos_dev_double_geodesic", "J_screw", "excess_screw", "rot_dev_screw", "pos_dev_screw"]


def _unit(rng) -> np.ndarray:
    u = rng.normal(size=3)
    return u / np.linalg.norm(u)


def _speed_class(speed: float) -> str:
    return "rest" if speed == 0 else ("slow" if speed < 1.0 else "fast")


def sample_cases(n_cases: int, seed: int = 0) -> list[dict]:
    """Random boundary data, reproducible from ``seed``.

    Relative motion ``g0^-1 gf = (exp(angle a^), distance d)`` with random unit axes a, d:
    angle uniform in [0.05, 3.0] rad, distance uniform in [0, 2] m. Boundary body twists
    ``speed * (max(angle, 0.5) u_w, max(distance, 0.5) u_v)`` (random unit u) with ``speed`` 0
    (rest-to-rest) for a fifth of the cases, else uniform in [0, 2] ("fast" above 1: the
    boundary speed exceeds the mean speed of the motion). Data whose De Casteljau polygon is
    undefined (a leg rotating by pi) are redrawn, so that both curves exist for every case.

    Parameters
    ----------
    n_cases : int
        Number of cases, >= 1.
    seed : int
        Seed of ``numpy.random.default_rng``.

    Returns
    -------
    list of dict
        Per case: ``case`` (index), ``g0``, ``gf`` (4, 4), ``X0``, ``Xf`` (6,) body twists
        (omega, v), ``T`` (1 s), ``angle`` (rad), ``distance`` (m), ``speed``.

    Raises
    ------
    ValueError
        n_cases not a positive integer.

    Examples
    --------
    >>> cases = sample_cases(3, seed=2003)
    >>> len(cases), sorted(cases[0])[:4], cases[0]["X0"].shape
    (3, ['T', 'X0', 'Xf', 'angle'], (6,))
    """
    if not isinstance(n_cases, (int, np.integer)) or n_cases < 1:
        raise ValueError(f"n_cases: expected a positive integer, got {n_cases!r}")
    rng = np.random.default_rng(seed)
    cases = []
    while len(cases) < n_cases:
        g0 = se3.pose(so3.exp(rng.uniform(0, np.pi) * _unit(rng)), rng.uniform(-1, 1, 3))
        angle, distance = rng.uniform(0.05, 3.0), rng.uniform(0.0, 2.0)
        gf = g0 @ se3.pose(so3.exp(angle * _unit(rng)), distance * _unit(rng))
        speed = 0.0 if rng.uniform() < 0.2 else rng.uniform(0.0, 2.0)
        scale = np.r_[max(angle, 0.5) * np.ones(3), max(distance, 0.5) * np.ones(3)]
        X0 = speed * scale * np.r_[_unit(rng), _unit(rng)]
        Xf = speed * scale * np.r_[_unit(rng), _unit(rng)]
        try:
            casteljau.cubic(g0, X0, gf, Xf, "double_geodesic", 1.0)  # both share the legs
        except ValueError:
            continue
        cases.append({"case": len(cases), "g0": g0, "X0": X0, "gf": gf, "Xf": Xf, "T": 1.0,
                      "angle": angle, "distance": distance, "speed": speed})
    return cases


def _deviation(poses_a: np.ndarray, poses_b: np.ndarray) -> tuple[float, float]:
    """Largest rotation angle of ``R_a^T R_b`` and largest ``|p_a - p_b|`` over the samples."""
    rel = np.einsum("nji,njk->nik", poses_a[:, :3, :3], poses_b[:, :3, :3])
    cos = np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1.0, 1.0)
    sin = np.linalg.norm(rel - np.transpose(rel, (0, 2, 1)), axis=(1, 2)) / (2 * np.sqrt(2))
    angles = np.arctan2(sin, cos)
    return float(angles.max()), float(np.linalg.norm(poses_a[:, :3, 3] - poses_b[:, :3, 3],
                                                     axis=1).max())


def run_case(case: dict, N: int = 64, M=None) -> dict:
    """One row of the study (see :data:`COLUMNS`); ``M`` a positive-definite 6x6 metric matrix
    (default M_dg(1, 1)). A plain function of picklable data, for any executor.

    Parameters
    ----------
    case : dict
        One entry of :func:`sample_cases`.
    N : int
        Intervals of the OCP discretisation.
    M : (6, 6) array_like, optional
        Positive-definite metric (default M_dg(1, 1)).

    Returns
    -------
    dict
        The :data:`COLUMNS` of the case and ``seconds`` (wall time).

    Raises
    ------
    ValueError
        An invalid metric.
    symse3.ocp.SolveError
        IPOPT did not converge.
    """
    metric = _metric.double_geodesic() if M is None else _metric.Metric(M)
    t0 = time.perf_counter()
    opt = solve_spline(case["g0"], case["X0"], case["gf"], case["Xf"], T=case["T"], N=N,
                       metric=metric)
    row = {"case": case["case"], "angle": case["angle"], "distance": case["distance"],
           "speed": case["speed"], "speed_class": _speed_class(case["speed"]),
           "J_opt": opt.cost, "iterations": opt.stats["iterations"]}
    for structure in STRUCTURES:
        curve = casteljau.cubic(case["g0"], case["X0"], case["gf"], case["Xf"], structure,
                                case["T"])
        J = acceleration_cost(curve, metric)
        rot, pos = _deviation(opt.poses, curve.pose(opt.times))
        row.update({f"J_{structure}": J, f"excess_{structure}": J / opt.cost - 1.0,
                    f"rot_dev_{structure}": rot, f"pos_dev_{structure}": pos})
    row["seconds"] = time.perf_counter() - t0
    return row


def run(n_cases: int, seed: int = 0, workers: int | None = None, executor=None, N: int = 64,
        M=None, progress: bool = True) -> list[dict]:
    """Run the study on ``sample_cases(n_cases, seed)``; rows in case order.

    ``workers``: number of processes (default: all cores; 1 runs serially in this process).
    ``executor``: any ``concurrent.futures.Executor`` to use instead (e.g. a Dask cluster's
    ``client.get_executor()``). Each row's ``seconds`` is its wall time (the only entry that
    depends on how the study was run). A tqdm progress bar shows completed cases.

    Parameters
    ----------
    n_cases : int
        Number of cases.
    seed : int
        Seed of :func:`sample_cases`.
    workers : int, optional
        Processes (default: all cores; 1: serial).
    executor : concurrent.futures.Executor, optional
        Used instead of a process pool.
    N : int
        Intervals of the OCP discretisation.
    M : (6, 6) array_like, optional
        Positive-definite metric.
    progress : bool
        Show a tqdm bar.

    Returns
    -------
    list of dict
        One row per case (:func:`run_case`), in case order.

    Raises
    ------
    ValueError, symse3.ocp.SolveError
        As :func:`sample_cases` and :func:`run_case`.
    """
    return run_all(run_case, sample_cases(n_cases, seed), (N, M), workers, executor, progress,
                   "ocp study")


def run_all(fn, cases: list[dict], args: tuple, workers: int | None, executor, progress: bool,
            desc: str) -> list[dict]:
    """``[fn(case, *args) for case in cases]`` (each case has its index in ``case["case"]``),
    serially (``workers`` = 1), on a process pool of ``workers`` (default: all cores), or on
    any ``concurrent.futures`` executor; rows in case order, with a tqdm progress bar."""
    from tqdm import tqdm

    rows: list[dict | None] = [None] * len(cases)
    bar = tqdm(total=len(cases), desc=desc, unit="case", disable=not progress)
    if workers is None:
        workers = os.cpu_count() or 1
    if executor is None and workers <= 1:
        for c in cases:
            rows[c["case"]] = fn(c, *args)
            bar.update()
    else:
        own = executor is None
        pool = cf.ProcessPoolExecutor(max_workers=workers) if own else executor
        try:
            futures = {pool.submit(fn, c, *args): c["case"] for c in cases}
            for fut in cf.as_completed(futures):
                rows[futures[fut]] = fut.result()
                bar.update()
        finally:
            if own:
                pool.shutdown()
    bar.close()
    return rows


def write_csv(rows: list[dict], path: Path, columns=None) -> Path:
    """The study table as CSV (``columns``, default :data:`COLUMNS`, and the per-case
    ``seconds`` if the rows have it).

    Parameters
    ----------
    rows : list of dict
        Rows of :func:`run`.
    path : str or pathlib.Path
        The CSV file to write.
    columns : list of str, optional
        The columns (default :data:`COLUMNS`).

    Returns
    -------
    pathlib.Path

    Examples
    --------
    >>> import pathlib, tempfile
    >>> row = {k: 0.0 for k in COLUMNS} | {"speed_class": "rest", "seconds": 0.1}
    >>> path = write_csv([row], pathlib.Path(tempfile.mkdtemp()) / "study.csv")
    >>> path.read_text().splitlines()[0].split(",")[:3]
    ['case', 'angle', 'distance']
    """
    path = Path(path)
    extra = ["seconds"] if rows and "seconds" in rows[0] else []
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=[*(columns or COLUMNS), *extra])
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.10g}" if isinstance(v, float) else v) for k, v in r.items()})
    return path


def summary(rows: list[dict]) -> dict:
    """Key numbers: median and maximum excess cost per structure, overall and by class (rest /
    slow / fast boundary speed; rotation below or above 2 rad), and the largest deviations.

    Parameters
    ----------
    rows : list of dict
        Rows of :func:`run`.

    Returns
    -------
    dict of str to float
        ``"cases"``; per structure ``"<structure>: median excess"``, ``"... max excess"``,
        ``"... share of cases within 1% of optimum"``, medians by class, ``"... max rotation
        deviation [rad]"``, ``"... max position deviation [m]"``; ``"median seconds per case"``.

    Examples
    --------
    >>> rows = [{f"{k}_{s}": v for s in STRUCTURES for k, v in (("excess", 0.001),
    ...          ("rot_dev", 0.0), ("pos_dev", 0.0))} | {"speed_class": "rest", "angle": 1.0,
    ...          "seconds": 0.5}]
    >>> summary(rows)["double_geodesic: share of cases within 1% of optimum"]
    1.0
    """
    out = {"cases": len(rows)}
    for s in STRUCTURES:
        ex = np.array([r[f"excess_{s}"] for r in rows])
        out[f"{s}: median excess"] = float(np.median(ex))
        out[f"{s}: max excess"] = float(ex.max())
        out[f"{s}: share of cases within 1% of optimum"] = float(np.mean(ex < 0.01))
        for cls in ("rest", "slow", "fast"):
            sel = [r[f"excess_{s}"] for r in rows if r["speed_class"] == cls]
            if sel:
                out[f"{s}: median excess, {cls}"] = float(np.median(sel))
        for name, keep in (("angle < 2 rad", lambda r: r["angle"] < 2.0),
                           ("angle >= 2 rad", lambda r: r["angle"] >= 2.0)):
            sel = [r[f"excess_{s}"] for r in rows if keep(r)]
            if sel:
                out[f"{s}: median excess, {name}"] = float(np.median(sel))
        out[f"{s}: max rotation deviation [rad]"] = float(max(r[f"rot_dev_{s}"] for r in rows))
        out[f"{s}: max position deviation [m]"] = float(max(r[f"pos_dev_{s}"] for r in rows))
    out["median seconds per case"] = float(np.median([r["seconds"] for r in rows]))
    return out
