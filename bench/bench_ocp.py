"""Cost of solving the acceleration-cost spline problem (paper Section 3.1) with ocp.solve_spline.

Generic boundary data, N = 64, M_dg(1, 1), T = 1:

* ours, reused: the NLP built once per (N, metric) and re-solved with new boundary data (they
  are NLP parameters); median over several data sets (the performance target: <= 0.3 s);
* ours, cold: the same after clearing the caches (interval functions + NLP construction);
* references a CasADi user would otherwise write, on the *same* NLP (same variables, same
  constraints, so the same optimum): ``nlpsol`` on the MX graph with CasADi's own derivatives,
  and the same with ``expand: True`` (SX), built once and reused too.
* the study (``symse3.ocp.study``): time per case, serial and on all cores.

Run: ``python bench/bench_ocp.py [--quick]``. Prints medians and ratios.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import casadi as ca
import numpy as np

from symse3 import metric, se3
from symse3.ocp import solve_spline, spline, study

N = 64


def cases(n, seed=0):
    rng = np.random.default_rng(seed)
    return [(se3.exp(0.5 * rng.normal(size=6)), 0.5 * rng.normal(size=6),
             se3.exp(rng.normal(size=6)), 0.5 * rng.normal(size=6)) for _ in range(n)]


def timed(fn, *args, **kw):
    t0 = time.perf_counter()
    out = fn(*args, **kw)
    return time.perf_counter() - t0, out


def reference_solvers():
    """nlpsol on our NLP's (x, p) -> (f, g) with CasADi's automatic derivatives."""
    M = metric.double_geodesic().M.tobytes()
    oracle = spline._problem(1, N, M, ()).solver.oracle()
    out = {}
    for name, extra in (("MX, CasADi derivatives", {}),
                        ("SX (expand), CasADi derivatives", {"expand": True})):
        t, solver = timed(ca.nlpsol, "reference", "ipopt", oracle, {**spline._IPOPT, **extra})
        out[name] = (t, solver)
    return out


def solve_reference(solver, case):
    g0, X0, gf, Xf = case
    _, _, w0, p, _ = spline._prepare(np.array([g0, gf]), np.array([X0, Xf]),
                                     np.array([0.0, 1.0]), N, None, None, None)
    t, sol = timed(solver, x0=w0, p=p, lbg=0, ubg=0)
    return t, float(sol["f"]), solver.stats()["iter_count"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    n_data = 5 if args.quick else 15
    data = cases(n_data)

    # cold: interval functions and NLP built from scratch, then one solve
    spline._problem.cache_clear()
    spline._interval.cache_clear()
    cold, first = timed(solve_spline, *data[0], N=N)
    spline._problem.cache_clear()
    cold_nlp, _ = timed(solve_spline, *data[0], N=N)  # interval functions cached: NLP only
    solve_spline(*data[0], N=N)

    warm, iters, ipopt_wall, costs = [], [], [], []
    for c in data:
        t, r = timed(solve_spline, *c, N=N)
        warm.append(t)
        iters.append(r.stats["iterations"])
        ipopt_wall.append(r.stats["wall_time"])
        costs.append(r.cost)
    med = statistics.median(warm)

    print(f"ocp.solve_spline: N = {N}, M_dg, generic data ({n_data} data sets), "
          f"{os.cpu_count()} cores")
    print(f"{'variant':<52s} {'median [s]':>11s} {'ratio':>8s} {'iterations':>11s}")
    print(f"{'ours, NLP reused (solve_spline, total)':<52s} {med:11.4f} {1.0:8.2f} "
          f"{statistics.median(iters):11.0f}")
    print(f"{'  of which inside IPOPT':<52s} {statistics.median(ipopt_wall):11.4f} "
          f"{statistics.median(ipopt_wall) / med:8.2f}")
    print(f"{'ours, cold (interval functions + NLP + solve)':<52s} {cold:11.4f} "
          f"{cold / med:8.2f} {first.stats['iterations']:11d}")
    print(f"{'ours, new N (NLP build + solve)':<52s} {cold_nlp:11.4f} {cold_nlp / med:8.2f}")
    for name, (build, solver) in reference_solvers().items():
        runs = [solve_reference(solver, c) for c in data[: max(3, n_data // 3)]]
        t = statistics.median(r[0] for r in runs)
        err = max(abs(r[1] - c) / c for r, c in zip(runs, costs, strict=False))
        print(f"{'reference: ' + name + ', build':<52s} {build:11.4f} {build / med:8.2f}")
        print(f"{'reference: ' + name + ', solve':<52s} {t:11.4f} {t / med:8.2f} "
              f"{statistics.median(r[2] for r in runs):11.0f}   (same optimum: rel. diff "
              f"{err:.1e})")

    n_cases = 8 if args.quick else 40
    t_serial, _ = timed(study.run, n_cases, seed=1, workers=1, progress=False)
    t_par, _ = timed(study.run, n_cases, seed=1, workers=os.cpu_count(), progress=False)
    print(f"\nocp.study ({n_cases} cases, N = {N}, M_dg): time per case")
    print(f"{'serial':<52s} {t_serial / n_cases:11.4f} {1.0:8.2f}")
    print(f"{f'{os.cpu_count()} processes':<52s} {t_par / n_cases:11.4f} "
          f"{t_par / t_serial:8.2f}")


if __name__ == "__main__":
    main()
