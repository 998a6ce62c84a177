"""Cost of solving the acceleration-cost spline problem (paper Section 3.1) with ocp.solve_spline.

Generic boundary data, N = 64, M_dg(1, 1), T = 1:

* ours, reused: the NLP built once per (N, metric) and re-solved with new boundary data (they
  are NLP parameters); median over several data sets (the performance target: <= 0.3 s);
* ours, cold: the same after clearing the caches (interval functions + NLP construction);
* references a CasADi user would otherwise write, on the *same* NLP (same variables, same
  constraints, so the same optimum): ``nlpsol`` on the MX graph with CasADi's own derivatives,
  and the same with ``expand: True`` (SX), built once and reused too.
* the study (``symse3.ocp.study``): time per case, serial and on all cores;
* re-solves in milliseconds, side by side in the same run: 1,000 calls of ``pin.aba`` (a fixed
  unit of work on this machine), today's reused IPOPT solve, ``symse3.ocp.Planner`` warm re-solves
  (the goal moved a little between calls, N = 64) and its first (cold) call, fatrop (CasADi's wheel)
  on the same stage NLP, and for the robot problem (the paper's mobile manipulator, T = 6 s,
  N = 60) ``solve_robot_motion`` cold and warm-started (its own IPOPT path) against
  ``symse3.ocp.RobotPlanner`` warm re-solves. Targets: Planner >= 10x faster than the reused IPOPT
  solve and <= 2x the 1,000 pin.aba calls; RobotPlanner >= 5x faster than its IPOPT path.

Run: ``python bench/bench_ocp.py [--quick] [--fast-only]``. Prints medians, ratios and the load
average of the machine (the ratios are measured side by side, so load affects both sides).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import casadi as ca
import numpy as np

from symse3 import metric, se3
from symse3.ocp import solve_spline, spline, study

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # bench/_crocoddyl.py
import _record  # noqa: E402 (bench/_record.py, on the path above)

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
    """nlpsol on our NLP's (x, p) -> (f, g) with CasADi's automatic derivatives (of the
    interval functions in SX: generated C has no derivatives)."""
    M = metric.double_geodesic().M.tobytes()
    oracle = spline._problem(1, N, M, (), False).solver.oracle()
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


def _aba_unit():
    """A function running 1,000 calls of pin.aba from Python on the mobile manipulator."""
    import pinocchio as pin

    from symse3.robot import mobile_manipulator

    robot = mobile_manipulator()
    model, data = robot.pin_model, robot.pin_model.createData()
    rng = np.random.default_rng(0)
    states = [(robot.pin_configuration(q), rng.normal(size=9), rng.normal(size=9))
              for q in robot.random_configurations(1000, rng)]

    def unit():
        for q, v, tau in states:
            pin.aba(model, data, q, v, tau)

    return unit


def _moved(g, rng, size=0.01):
    return g @ se3.exp(size * rng.normal(size=6))


def _fatrop(data, costs):
    """fatrop (CasADi's wheel) on the stage form of the spline NLP (the Planner's stage
    functions, SX-expanded; the fixed initial components as stage-0 equalities), started from
    the optimum: (median seconds, largest relative J difference), or None if it does not run."""
    from symse3.ocp import planner as pl

    stage = pl._stage_function(metric.double_geodesic().M)
    x = [ca.SX.sym(f"x{k}", 18) for k in range(N + 1)]
    u = [ca.SX.sym(f"u{k}", 12) for k in range(N)]
    P, X0, Xf = ca.SX.sym("P", 13, N), ca.SX.sym("X0", 6), ca.SX.sym("Xf", 6)
    w, g, f = [], [], 0
    for k in range(N):
        nxt, _, cost = stage(x[k], u[k], P[:, k])
        w += [x[k], u[k]]
        g.append(x[k + 1] - nxt)                      # fatrop wants +I on x_{k+1}
        if k == 0:
            g.append(x[0][:12] - ca.vertcat(ca.SX.zeros(6), X0))
        f += cost
    w.append(x[N])
    g.append(x[N][:12] - ca.vertcat(ca.SX.zeros(6), Xf))
    nlp = {"x": ca.vertcat(*w), "p": ca.vertcat(ca.vec(P), X0, Xf), "f": f, "g": ca.vertcat(*g)}
    n_g = nlp["g"].shape[0]
    try:
        solver = ca.nlpsol("fatrop_spline", "fatrop", nlp, {
            "structure_detection": "auto", "print_time": False, "expand": True,
            "equality": [True] * n_g, "fatrop": {"print_level": 0, "tol": 1e-11}})
    except RuntimeError as err:
        print(f"fatrop: not available ({' '.join(str(err).split())[:200]})")
        return None
    times, errs = [], []
    for c, J in zip(data, costs, strict=True):
        ref = solve_spline(*c, N=N)
        states = np.vstack([np.zeros((6, N + 1)), ref.twists.T, ref.accelerations.T])
        w0 = np.concatenate([np.r_[states[:, k], states[6:, k + 1]] for k in range(N)]
                            + [states[:, N]])
        P0 = np.vstack([pl._relative_poses(ref.poses), np.full((1, N), 1.0 / N)])
        t, sol = timed(solver, x0=w0, p=np.r_[P0.ravel(order="F"), c[1], c[3]], lbg=0, ubg=0)
        times.append(t)
        errs.append(abs(float(sol["f"]) - J) / J)
    return statistics.median(times), max(errs)


def _rounds(variants: dict, goals) -> dict:
    """Each variant ``name -> fn(goal)`` timed once per goal, the variants one after the other
    in every round (interleaved, so a change of the machine's load affects all of them):
    ``name -> [(seconds, result), ...]``."""
    out = {name: [] for name in variants}
    for g in goals:
        for name, fn in variants.items():
            out[name].append(timed(fn, g))
    return out


def _ratio(rows, a: str, b: str) -> float:
    """The median over the rounds of time(a) / time(b)."""
    return statistics.median(ta / tb for (ta, _), (tb, _) in zip(rows[a], rows[b], strict=True))


def _ms(t: float) -> str:
    return f"{t:.3g} s" if t >= 1 else f"{t * 1e3:.3g} ms"


def fast_paths(quick: bool, run: _record.Run) -> None:
    """The re-solve section of the module docstring."""
    from symse3 import sim
    from symse3.ocp import Planner, RobotPlanner, solve_robot_motion
    from symse3.robot import mobile_manipulator

    rng = np.random.default_rng(1)
    n_moves = 10 if quick else 40
    aba = _aba_unit()
    base = cases(1)[0]
    solve_spline(*base, N=N)                                    # the NLP is built
    goals = [base[2]]
    for _ in range(n_moves):
        goals.append(_moved(goals[-1], rng))
    planner = Planner(N=N)
    cold, first = timed(planner.solve, base[0], base[1], goals[0], base[3], 1.0)
    previous = {"planner": first}

    def plan(g):
        previous["planner"] = planner.solve(base[0], base[1], g, base[3], 1.0)
        return previous["planner"]

    # IPOPT from the Planner's previous solution: the same branch of optima (with large
    # rotations the problem has several local minima, and De Casteljau's warm start may pick
    # another)
    rows = _rounds({
        "aba": lambda g: aba(),
        "ipopt": lambda g: solve_spline(base[0], base[1], g, base[3], N=N),
        "same": lambda g: solve_spline(base[0], base[1], g, base[3], N=N,
                                       warm_start=previous["planner"]),
        "planner": plan}, goals[1:])
    err = max(abs(r.cost - i.cost) / i.cost
              for (_, r), (_, i) in zip(rows["planner"], rows["same"], strict=True))
    med = {k: statistics.median(t for t, _ in v) for k, v in rows.items()}
    chords = statistics.median(r.stats["chord_steps"] for _, r in rows["planner"])
    load = os.getloadavg()[0]
    print(f"\nRe-solves, N = {N}, M_dg, the goal moved by 0.01 (rad, m) between calls "
          f"({n_moves} rounds, the variants interleaved), load average {load:.2f} on "
          f"{os.cpu_count()} cores")
    print(f"{'variant':<52s} {'median [s]':>11s} {'vs IPOPT':>9s} {'vs 1000 aba':>12s}")
    table = [("1,000 calls of pin.aba (the unit)", med["aba"]),
             ("solve_spline, NLP reused (IPOPT)", med["ipopt"]),
             ("solve_spline from the previous solution (IPOPT)", med["same"]),
             (f"Planner.solve, warm ({chords:.0f} chord steps)", med["planner"]),
             (f"Planner.solve, first call ({first.stats['iterations']} steps)", cold)]
    fat = _fatrop(cases(3), [solve_spline(*c, N=N).cost for c in cases(3)])
    if fat is not None:
        table.append(("fatrop on the stage NLP, from the optimum", fat[0]))
    for name, t in table:
        print(f"{name:<52s} {t:11.5f} {med['ipopt'] / t:9.1f} {t / med['aba']:12.2f}")
    print(f"Planner vs IPOPT from the previous solution: largest relative difference in J "
          f"{err:.1e}" + (f"; fatrop {fat[1]:.1e}" if fat else ""))
    run.tables["planner"] = _record.markdown(
        ["variant", "median", "reused IPOPT / this", "1,000 `pin.aba` / this", "target"],
        [[name, _ms(t), f"{med['ipopt'] / t:.3g}", f"{med['aba'] / t:.3g}",
          "≥ 10, ≥ 0.5" if name.startswith("Planner.solve, warm") else ""]
         for name, t in table])
    run.numbers.update({"planner warm ms": med["planner"] * 1e3,
                        "IPOPT / planner": _ratio(rows, "ipopt", "planner"),
                        "aba / planner": _ratio(rows, "aba", "planner"),
                        "planner J difference": err, "aba unit ms": med["aba"] * 1e3})
    print(f"targets (medians of the per-round ratios): IPOPT / Planner = "
          f"{_ratio(rows, 'ipopt', 'planner'):.1f} (>= 10), Planner / 1000 aba = "
          f"{_ratio(rows, 'planner', 'aba'):.2f} (<= 2)")

    robot = mobile_manipulator()
    ref = sim.paper_reference(robot)
    gf, Xf = ref.pose(ref.T), ref.twist(ref.T)
    moves = [gf]
    for _ in range(4 if quick else 12):
        moves.append(_moved(moves[-1], rng, 0.005))
    t_cold, t_cold_ip, motion, cold_ip = _cold_solves(robot, gf, Xf, 2 if quick else 5)
    last = {"own": motion}

    def own(g):
        last["own"] = solve_robot_motion(robot, sim.PAPER_Q0, g, 6.0, Xf=Xf,
                                         warm_start=last["own"])
        return last["own"]

    rp = RobotPlanner(robot, N=60)
    rp.solve(sim.PAPER_Q0, gf, 6.0, Xf=Xf)
    variants = {"own": own, "fast": lambda g: rp.solve(sim.PAPER_Q0, g, 6.0, Xf=Xf)}
    peers, cold_peers = _crocoddyl_variants(robot, gf, Xf)
    rows = _rounds(variants | peers, moves[1:])
    err = max(abs(f.J - o.J) / o.J for (_, f), (_, o) in zip(rows["fast"], rows["own"],
                                                              strict=True))
    t_own = statistics.median(t for t, _ in rows["own"])
    t_fast = statistics.median(t for t, _ in rows["fast"])
    its = statistics.median(m.stats["iterations"] for _, m in rows["fast"])
    solvers = {m.stats["solver"] for _, m in rows["fast"]}
    print(f"\nsolve_robot_motion, the paper robot, T = 6 s, N = 60, the goal moved by 0.005 "
          f"between calls ({len(moves) - 1} rounds, interleaved), load average "
          f"{os.getloadavg()[0]:.2f}")
    for name, t in (("solve_robot_motion, cold (IPOPT)", t_cold),
                    (f"RobotPlanner cold='interior-point', first call "
                     f"({cold_ip.stats['iterations']} iterations)", t_cold_ip),
                    ("solve_robot_motion, warm (IPOPT, its own path)", t_own),
                    (f"RobotPlanner.solve, warm ({its:.0f} interior-point iterations)", t_fast)):
        print(f"{name:<60s} {t:9.4f} {t_own / t:9.1f}")
    print(f"RobotPlanner vs IPOPT: largest relative difference in J {err:.1e}; solvers used "
          f"{sorted(solvers)}; target IPOPT / RobotPlanner = {_ratio(rows, 'own', 'fast'):.1f} "
          f"(median of the per-round ratios, >= 5)")
    run.tables["robot"] = _record.markdown(
        ["variant", "median", "IPOPT warm / this", "target"],
        [["`solve_robot_motion`, cold (IPOPT)", _ms(t_cold), f"{t_own / t_cold:.2g}", ""],
         [f"`RobotPlanner(cold=\"interior-point\")`, first call "
          f"({cold_ip.stats['iterations']} iterations)", _ms(t_cold_ip),
          f"{t_own / t_cold_ip:.2g}", "≤ 0.5 s"],
         ["`solve_robot_motion`, warm-started (IPOPT, its own path)", _ms(t_own), "1", ""],
         [f"`RobotPlanner.solve`, warm ({its:.0f} interior-point iterations)", _ms(t_fast),
          f"{t_own / t_fast:.3g}", "≥ 5"]])
    print(f"cold interior point vs IPOPT: relative difference in J "
          f"{abs(cold_ip.J - motion.J) / motion.J:.1e}, IPOPT / interior point "
          f"{t_cold / t_cold_ip:.2f} (medians of interleaved cold solves)")
    run.numbers.update({"robot cold interior-point s": t_cold_ip,
                        "robot cold IPOPT / interior-point": t_cold / t_cold_ip,
                        "robot cold J difference": abs(cold_ip.J - motion.J) / motion.J})
    run.numbers.update({"robot cold s": t_cold, "robot IPOPT warm ms": t_own * 1e3,
                        "robot planner warm ms": t_fast * 1e3,
                        "IPOPT / robot planner": _ratio(rows, "own", "fast"),
                        "robot planner J difference": err, "robot planner iterations": its})
    _print_crocoddyl(rows, peers, cold_peers, t_cold, t_cold_ip, run)


def _cold_solves(robot, gf, Xf, rounds: int):
    """Medians of interleaved cold solves of the paper task: ``solve_robot_motion`` (IPOPT) and
    a ``RobotPlanner(cold="interior-point")`` first call (its interior point built
    beforehand); (t_ipopt, t_interior, the IPOPT motion, the interior-point motion)."""
    from symse3 import sim
    from symse3.ocp import RobotPlanner, solve_robot_motion

    planner = RobotPlanner(robot, N=60, cold="interior-point")
    print(f"cold interior point built in {planner.build_time:.1f} s (not timed below)")

    def interior():
        planner.reset()
        return planner.solve(sim.PAPER_Q0, gf, 6.0, Xf=Xf)

    times = {"ipopt": [], "interior": []}
    for _ in range(rounds):
        t, motion = timed(solve_robot_motion, robot, sim.PAPER_Q0, gf, 6.0, Xf=Xf)
        times["ipopt"].append(t)
        t, cold = timed(interior)
        times["interior"].append(t)
    if cold.stats["solver"] != "interior-point":
        print("cold interior point: did not converge, IPOPT took over")
    return (statistics.median(times["ipopt"]), statistics.median(times["interior"]), motion,
            cold)


def _crocoddyl_variants(robot, gf, Xf):
    """Crocoddyl's FDDP and BoxFDDP (Euler and RK4) on the same task, warm-started from their
    previous solution, as ``_rounds`` variants; and their cold first solves. Empty when
    Crocoddyl is not there or is a mismatched build (bench/_crocoddyl.py says how to install
    it)."""
    import _crocoddyl

    from symse3 import sim

    why = _crocoddyl.problem_check(robot)
    if why is not None:
        print(f"\nCrocoddyl: skipped, {why}")
        return {}, {}
    variants, cold = {}, {}
    for name, integrator, box in (("FDDP, Euler", "euler", False),
                                  ("BoxFDDP, Euler", "euler", True),
                                  ("FDDP, RK4", "rk4", False), ("BoxFDDP, RK4", "rk4", True)):
        t0 = time.perf_counter()
        peer = _crocoddyl.Crocoddyl(robot, 60, 6.0, integrator, box)
        first = peer.solve(sim.PAPER_Q0, np.zeros(robot.nq), gf, Xf)
        cold[name] = (time.perf_counter() - t0, first)
        variants[name] = (lambda p: lambda g: p.solve(sim.PAPER_Q0, np.zeros(robot.nq), g,
                                                      Xf))(peer)
    return variants, cold


def _print_crocoddyl(rows, peers, cold, t_cold, t_cold_ip, run):
    """The peers' rows beside RobotPlanner's (medians of the per-round ratios: their time over
    RobotPlanner's, above 1 means RobotPlanner is faster)."""
    if not peers:
        return
    import crocoddyl
    import pinocchio as pin

    print(f"\nCrocoddyl {crocoddyl.__version__} (pinocchio {pin.__version__}) on the same task, "
          "interleaved with the rows above: tracking cost, goal as terminal penalties, torque "
          "box only at the nodes (BoxFDDP); ratio = its time / RobotPlanner's")
    print(f"{'solver':<28s} {'cold [s]':>9s} {'its':>5s} {'warm [s]':>9s} {'its':>5s} "
          f"{'ratio':>7s} {'goal miss [m]':>14s}")
    fast = statistics.median(t for t, _ in rows["fast"])
    its = statistics.median(m.stats['iterations'] for _, m in rows['fast'])
    print(f"{'RobotPlanner (ours)':<28s} {t_cold:9.3f} {'IPOPT':>5s} {fast:9.4f} "
          f"{its:5.0f} {1.0:7.2f} {'0 (hard)':>14s}")
    table = [["**`RobotPlanner`** (cold: `solve_robot_motion`, IPOPT)", _ms(t_cold), "",
              f"**{_ms(fast)}**", f"{its:.0f}", "1", "0 (hard constraint)"],
             ["**`RobotPlanner(cold=\"interior-point\")`**", _ms(t_cold_ip), "", "", "", "",
              "0 (hard constraint)"]]
    for name in peers:
        t, first = cold[name]
        warm = statistics.median(s for s, _ in rows[name])
        its = statistics.median(r["iterations"] for _, r in rows[name])
        miss = max(r["goal_distance"] for _, r in rows[name])
        print(f"{name:<28s} {t:9.3f} {first['iterations']:5d} {warm:9.4f} {its:5.0f} "
              f"{_ratio(rows, name, 'fast'):7.2f} {miss:14.1e}")
        table.append([name, _ms(t), f"{first['iterations']}", _ms(warm), f"{its:.0f}",
                      f"{_ratio(rows, name, 'fast'):.2g}", f"{miss:.1e} m"])
        key = name.replace(",", "")
        run.numbers.update({f"{key} warm ms": warm * 1e3, f"{key} cold s": t,
                            f"{key} / robot planner": _ratio(rows, name, "fast")})
    run.tables["crocoddyl"] = _record.markdown(
        ["solver", "cold", "iterations", "warm re-solve", "iterations",
         "its time / RobotPlanner's", "end effector from the goal"], table)
    run.rounds += f", crocoddyl {crocoddyl.__version__}"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--fast-only", action="store_true", help="only the re-solve section")
    args = ap.parse_args()
    import pinocchio as pin

    if args.fast_only:
        run = _record.Run("ocp_fast", "the reference's median time / ours (IPOPT's, 1,000 "
                          "`pin.aba` calls', a Crocoddyl solver's over our planner's), per round, "
                          "median over the rounds", f"the variants interleaved in each of the "
                          f"rounds (pinocchio {pin.__version__})",
                          command="bench/bench_ocp.py --fast-only")
        fast_paths(args.quick, run)
        run.save(args.quick)
        return
    run = _record.Run("ocp", "the reference's median time / ours (NLP reused)",
                      "medians over the data sets")
    n_data = 5 if args.quick else 15
    data = cases(n_data)

    # cold: interval functions and NLP built from scratch, then one solve
    spline._problem.cache_clear()
    spline._interval.cache_clear()
    spline._compiled_interval.cache_clear()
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
    spline_rows = [["ours, NLP reused (`solve_spline`, total)", f"{med:.3g}", "1",
                    f"{statistics.median(iters):.0f}"],
                   ["  of which inside IPOPT", f"{statistics.median(ipopt_wall):.3g}",
                    f"{statistics.median(ipopt_wall) / med:.2f}", ""],
                   ["ours, cold (interval functions + NLP + solve)", f"{cold:.3g}",
                    f"{cold / med:.3g}", f"{first.stats['iterations']}"],
                   ["ours, new N (NLP build + solve)", f"{cold_nlp:.3g}",
                    f"{cold_nlp / med:.3g}", ""]]
    run.numbers.update({"reused s": med, "cold s": cold, "new N s": cold_nlp})
    for name, (build, solver) in reference_solvers().items():
        runs = [solve_reference(solver, c) for c in data[: max(3, n_data // 3)]]
        t = statistics.median(r[0] for r in runs)
        err = max(abs(r[1] - c) / c for r, c in zip(runs, costs, strict=False))
        print(f"{'reference: ' + name + ', build':<52s} {build:11.4f} {build / med:8.2f}")
        print(f"{'reference: ' + name + ', solve':<52s} {t:11.4f} {t / med:8.2f} "
              f"{statistics.median(r[2] for r in runs):11.0f}   (same optimum: rel. diff "
              f"{err:.1e})")
        spline_rows += [[f"reference: {name}, build", f"{build:.3g}", f"{build / med:.3g}", ""],
                        [f"reference: {name}, solve", f"{t:.3g}", f"{t / med:.3g}",
                         f"{statistics.median(r[2] for r in runs):.0f}"]]
        run.numbers[f"{name} solve / ours"] = t / med
        run.numbers[f"{name} same optimum"] = err
    run.tables["spline"] = _record.markdown(
        ["variant", "median [s]", "this / ours (NLP reused)", "iterations"], spline_rows)

    n_cases = 8 if args.quick else 40
    t_serial, _ = timed(study.run, n_cases, seed=1, workers=1, progress=False)
    t_par, _ = timed(study.run, n_cases, seed=1, workers=os.cpu_count(), progress=False)
    print(f"\nocp.study ({n_cases} cases, N = {N}, M_dg): time per case")
    print(f"{'serial':<52s} {t_serial / n_cases:11.4f} {1.0:8.2f}")
    print(f"{f'{os.cpu_count()} processes':<52s} {t_par / n_cases:11.4f} "
          f"{t_par / t_serial:8.2f}")
    run.numbers.update({"study cases": n_cases, "study serial s per case": t_serial / n_cases,
                        "study parallel s per case": t_par / n_cases})
    fast_paths(args.quick, run)
    run.save(args.quick)


if __name__ == "__main__":
    main()
