"""The ``symse3`` command line: reproduce the paper, run the benchmarks, generate C.

Examples::

    symse3 reproduce                      # every figure and study, report in ./reproduction/
    symse3 reproduce --out /tmp/r --only fig02 fig05
    symse3 bench                          # the benchmark tables (from a clone of the repository)
    symse3 codegen --out build/c          # C for the shipped mobile manipulator
    symse3 codegen --urdf my_arm.urdf --tip tool0 --out build/c   # ... for your own robot
    symse3 codegen --urdf panda.urdf --tip panda_hand --base planar --out build/c  # on a base

Errors a user can fix (no C compiler, a bad URDF, an unknown frame or step, an output folder that
cannot be written) end with one line ``symse3: error: ...`` and exit code 2. Set
``SYMSE3_DEBUG=1`` to see the full traceback instead. ``symse3 reproduce`` runs every step even
when one fails: the report gives the failed step with its one-line error, and the exit code is 1
when a step failed or a claim of the paper (or a consistency check) did not hold.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import json
import multiprocessing
import os
import subprocess
import sys
import time
from pathlib import Path

from symse3 import __version__

REPO = Path(__file__).resolve().parent.parent
#: benchmarks that ``symse3 bench`` runs only when named with --only
OPT_IN_BENCHMARKS = {"native"}


class UserError(Exception):
    """An error a user can fix; printed as one line, exit code 2."""


def _one_line(text: str, limit: int = 400) -> str:
    line = " ".join(str(text).split())
    return line if len(line) <= limit else line[: limit - 3] + "..."


def _positive(text: str) -> int:
    """An argparse type: a positive integer."""
    if not text.isdigit() or int(text) < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return int(text)


def _writable_folder(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".symse3-write-test"
        probe.touch()
        probe.unlink()
    except OSError as err:
        raise UserError(f"cannot write to the output folder {out}: "
                        f"{err.strerror or err}") from None


def _need_compiler(what: str) -> None:
    from symse3.codegen import CompilerNotFound, find_compiler

    try:
        find_compiler()
    except CompilerNotFound as err:
        raise UserError(f"{what} needs a C compiler: {err}") from None


def _reproduce(args) -> int:
    from tqdm import tqdm

    from symse3 import figures, report

    out = Path(args.out)
    names = figures.steps()
    if args.only:
        unknown = [n for n in args.only if not any(s.startswith(n) for s in names)]
        if unknown:
            raise UserError(f"unknown step(s) {', '.join(unknown)}; available: "
                            f"{', '.join(names)}")
        names = [s for s in names if any(s.startswith(n) for n in args.only)]
    if args.record and (args.quick or args.only or not (REPO / "docs" / "data").is_dir()):
        raise UserError("--record needs a full run (no --quick, no --only) from a clone of the "
                        "repository (its docs/data/ folder)")
    _need_compiler("symse3 reproduce")  # the simulator and IK steps run generated C
    _writable_folder(out)
    conditions = report.RunConditions.now()
    start = time.perf_counter()
    bar = tqdm(total=len(names), unit="step", disable=args.quiet)
    done = _run_steps(names, out, args, bar)
    bar.close()
    sections = [done[name] for name in names]
    total = time.perf_counter() - start
    written = report.write(sections, out, total, quick=args.quick,
                           conditions=conditions.ended())
    for s in sections:  # also with --quiet: the steps that did not run, and why
        if s.status != "done":
            print(f"symse3: {s.status} {s.name}: {s.reason}", file=sys.stderr)
    if not args.quiet:
        for s in sections:
            print(f"  {s.name:<32s} {s.seconds:7.1f} s  {s.status}")
        print(f"wrote {len(sections)} steps and {written[0]} (+ .html) in {total:.0f} s")
    if args.record:
        missing = [s.name for s in sections if s.status != "done"]
        if missing:   # the pages quote every step: a partial record would break the docs
            print(f"symse3: --record: not written, steps not done: {', '.join(missing)}",
                  file=sys.stderr)
            return 1
        print(f"wrote {_record(sections, out, conditions.ended(), total)}")
    if report.failed(sections, args.quick):
        print(f"symse3: the reproduction failed: see the verdict of {written[1]}",
              file=sys.stderr)
        return 1
    return 0


def _record(sections, out: Path, conditions, total: float) -> Path:
    """The numbers of every step that ran, with the run's conditions, into the repository's
    ``docs/data/reproduction.json``: the one source of the reproduction's figures that the
    documentation quotes (``{{ repro STEP | KEY }}``, docs/_hooks/numbers.py)."""
    steps = {s.name: json.loads((out / f"{s.name}.json").read_text()) for s in sections
             if s.status == "done" and (out / f"{s.name}.json").is_file()}
    for name, numbers in steps.items():   # a step's numbers for the documentation only
        cells = out / f"{name}_cells.json"
        if cells.is_file():
            numbers.update(json.loads(cells.read_text()))
    steps["timing"] = {"total seconds": total,
                       **{f"{s.name} seconds": s.seconds for s in sections}}
    record = {"command": "symse3 reproduce --record", "commit": conditions.commit,
              "date": conditions.date, "cpu": conditions.cpu, "cores": conditions.cores,
              "load": [conditions.load_start, conditions.load_end],
              "versions": conditions.versions, "steps": steps}
    path = REPO / "docs" / "data" / "reproduction.json"
    path.write_text(json.dumps(record, indent=1, ensure_ascii=False) + "\n")
    return path


def _run_steps(names: list[str], out: Path, args, bar) -> dict:
    """The report section of each step, by name. The steps that may share the machine run
    ``args.jobs`` at a time on worker processes; then those that must have it to themselves
    (:func:`symse3.figures.runs_alone`: they time themselves or use every core) run here, one
    after the other."""
    from symse3 import figures, report

    alone = [n for n in names if figures.runs_alone(n)]
    shared = [n for n in names if n not in alone]
    done = {}
    if args.jobs > 1 and len(shared) > 1:
        bar.set_description(f"{len(shared)} steps, {args.jobs} at a time")
        # the studies (the long steps) first, so that the workers finish together
        lost = _on_workers(sorted(shared, key=lambda n: not n.startswith("study")), out, args,
                           args.jobs, done, bar)
        for name in lost:   # a worker died (a crash, a kill): each again on its own worker
            for why in _on_workers([name], out, args, 1, done, bar).values():
                done[name] = report.not_run(name, "failed", _one_line(why))
                bar.update()
        shared = []
    for name in shared + alone:
        bar.set_description(name)
        done[name] = _step(name, out, args)
        bar.update()
    return done


def _on_workers(names: list[str], out: Path, args, jobs: int, done: dict, bar) -> dict:
    """Run the steps on ``jobs`` spawned worker processes (a fork would copy this process's
    threads' locks) into ``done``; returns the steps lost to a worker that died, with why."""
    lost = {}
    context = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(jobs, mp_context=context) as pool:
        futures = {pool.submit(_step, n, out, args, True): n for n in names}
        for future in cf.as_completed(futures):
            try:
                done[futures[future]] = future.result()
                bar.update()
            except cf.BrokenExecutor as err:
                lost[futures[future]] = f"{type(err).__name__}: {err}"
    return lost


def _step(name: str, out: Path, args, quiet: bool = False):
    """Run one step into its report section; a step that fails or is skipped becomes a section
    that says so (one line), and the run goes on."""
    from symse3 import figures, report

    t0 = time.perf_counter()
    try:
        paths = figures.run(name, out, quick=args.quick, quiet=args.quiet or quiet)
        return report.section_for(name, paths, time.perf_counter() - t0)
    except figures.StepSkipped as why:
        return report.not_run(name, "skipped", str(why))
    except Exception as err:
        if os.environ.get("SYMSE3_DEBUG"):
            raise
        return report.not_run(name, "failed", _one_line(f"{type(err).__name__}: {err}"),
                              time.perf_counter() - t0)


def _bench(args) -> int:
    folder = REPO / "bench"
    scripts = sorted(folder.glob("bench_*.py")) if folder.is_dir() else []
    if not scripts:
        raise UserError(f"no benchmark scripts found in {folder}: run from a clone of symse3 "
                        "(an installed wheel has no bench/)")
    if args.only:
        available = [s.stem.removeprefix("bench_") for s in scripts]
        unknown = [n for n in args.only if not any(n in a for a in available)]
        if unknown:
            raise UserError(f"unknown benchmark(s) {', '.join(unknown)}; available: "
                            f"{', '.join(available)}")
        scripts = [s for s in scripts if any(n in s.stem for n in args.only)]
    else:  # opt-in: minutes of C++ compilation (symse3 bench --only native)
        scripts = [s for s in scripts if s.stem.removeprefix("bench_") not in OPT_IN_BENCHMARKS]
    _need_compiler("symse3 bench")  # every benchmark times generated C
    for script in scripts:
        print(f"== {script.stem}", flush=True)
        proc = subprocess.run([sys.executable, str(script)])
        if proc.returncode != 0:
            raise UserError(f"{script.name} failed with exit code {proc.returncode} "
                            "(its output is above)")
    return 0


def _numbers(text: str, option: str, count: int | None = None) -> list[float]:
    """``a,b,c`` as floats; UserError naming the option otherwise."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if not values or (count is not None and len(values) != count):
        size = f"{count} " if count else ""
        raise UserError(f"{option}: expected {size}comma-separated numbers, got {text!r}")
    return values


def _locks(items) -> dict[str, float] | None:
    if not items:
        return None
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise UserError(f"--lock: expected JOINT=VALUE, got {item!r}")
        out[name] = _numbers(value, f"--lock {name}", 1)[0]
    return out


def _codegen(args) -> int:
    from symse3 import codegen_robot

    if (args.urdf is not None or args.mjcf is not None) and args.tip is None:
        raise UserError("--tip FRAME is required with --urdf and --mjcf (the end-effector "
                        "frame's name)")
    if args.urdf is not None and args.mjcf is not None:
        raise UserError("give --urdf or --mjcf, not both")
    options = {"locked": _locks(args.lock), "base": args.base,
               "armature": None if args.armature is None else _numbers(args.armature,
                                                                        "--armature"),
               "gravity": None if args.gravity is None else _numbers(args.gravity, "--gravity", 3)}
    out = Path(args.out)
    _writable_folder(out)
    paths = codegen_robot.generate(urdf=args.urdf, tip=args.tip, out=out, mjcf=args.mjcf,
                                   **options)
    for p in paths:
        print(p)
    return 0


_MAIN_EXAMPLES = """\
examples:
  symse3 reproduce                         # every figure and study, report in ./reproduction/
  symse3 reproduce --out /tmp/r --only fig02 fig05
  symse3 bench                             # the benchmark tables (from a clone of the repository)
  symse3 codegen --out build/c             # C for the shipped mobile manipulator
  symse3 codegen --urdf my_arm.urdf --tip tool0 --out build/c   # ... for your own robot
  symse3 COMMAND --help                    # what each command does, with more examples

Errors you can fix (no C compiler, a bad URDF, an unknown frame or step, an output folder that
cannot be written) end with one line "symse3: error: ..." and exit code 2; set SYMSE3_DEBUG=1
for the full traceback. Documentation: docs/ (mkdocs serve), README.md."""

_REPRODUCE_HELP = """\
Reproduce the paper: run every figure and study step (Figures 2-10, the De Casteljau vs optimum
study, the controller study) and write the report, report.md and report.html, with every
figure (PNG + PDF), the study tables (CSV) and the key numbers into the output folder.
The steps run two at a time on worker processes (--jobs), then those that time themselves
or use every core (the speed and receding-horizon studies, the two OCP studies) one by one.
A progress bar runs across the steps; the whole run takes about 3 minutes on 2 cores the
first time (gcc compiles the generated C once), about 1.5 minutes after that.
A step that fails does not stop the others: the report names it with its error, and the exit
code is 1 (also when a claim of the paper does not hold; speed targets do not count).
Needs a C compiler (cc, gcc or clang; or set CC): the IK and simulator steps run generated C."""

_REPRODUCE_EXAMPLES = """\
examples:
  symse3 reproduce                        # everything, into ./reproduction/
  symse3 reproduce --out /tmp/repro       # somewhere else
  symse3 reproduce --only fig02 fig05     # only the steps whose names start with these
  symse3 reproduce --only study --quick   # the studies, with fewer cases (a smoke test)
  symse3 reproduce --quiet                # no progress bars, no summary (for scripts)

steps: {steps}"""

_BENCH_HELP = """\
Run the benchmark scripts bench/bench_*.py of a clone of the repository and print their tables:
generated C against the reference a user would otherwise pick (Pinocchio from Python, numpy,
scipy), medians and ratios measured side by side in one run. Results are in docs/benchmarks.md."""

_BENCH_EXAMPLES = """\
examples:
  symse3 bench                  # all but native (a few minutes)
  symse3 bench --only se3       # bench_se3.py only
  symse3 bench --only dynamics ik
  symse3 bench --only native    # Pinocchio's C++ beside our C (opt-in: compiles for minutes)

benchmarks: {benches}"""

_CODEGEN_HELP = """\
Generate C for a robot: the workspace controller (Prop. 3 pulled back to the joints, both
pull-backs), the joint-space controller (eq. 22), forward and inverse dynamics, kinematics, and
one closed-loop simulator step per controller. Writes <robot>_symse3.c and <robot>_symse3.h
(plain C99, no dependency but libm) into the output folder. Without --urdf: the shipped Puma 560
on a Nomad XR4000 base. With --urdf: the chain from the URDF's root to --tip; every other joint
is locked (at 0 clamped into its limits, or at the value of --lock), --lock also holds joints of
the chain; --base planar puts a holonomic base (base_x, base_y, base_yaw) under the root.
docs/robot.md says what a tree becomes; docs/tutorials/c-loop.md shows how to call the C."""

_CODEGEN_EXAMPLES = """\
examples:
  symse3 codegen                                         # shipped robot, into ./generated/
  symse3 codegen --out build/c
  symse3 codegen --urdf my_arm.urdf --tip tool0 --out build/c
  symse3 codegen --mjcf mujoco_menagerie/universal_robots_ur5e --tip wrist_3_link --base planar
  symse3 codegen --urdf panda.urdf --tip panda_hand --lock panda_finger_joint1=0.02 \\
      --base planar --armature 0,0,0,0.1,0.1,0.1,0.1,0.05,0.05,0.05 --gravity 0,0,-9.81
  cc -O2 -c build/c/my_arm_symse3.c -o build/c/my_arm_symse3.o   # then link it with your loop"""


def _bench_names() -> str:
    folder = REPO / "bench"
    names = [s.stem.removeprefix("bench_") for s in sorted(folder.glob("bench_*.py"))]
    return ", ".join(names) if names else "(none: run from a clone of the repository)"


def _step_names() -> str:
    try:
        from symse3 import figures

        return ", ".join(figures.steps())
    except ImportError:
        return "(the figures package is not installed)"


def parser() -> argparse.ArgumentParser:
    """The argument parser of the ``symse3`` command."""
    raw = argparse.RawDescriptionHelpFormatter
    p = argparse.ArgumentParser(
        prog="symse3",
        description="Geometric motion control on SE(3) (Altafini's mobile-manipulator paper), "
        "with CasADi: figures, studies, benchmarks and generated C.",
        epilog=_MAIN_EXAMPLES,
        formatter_class=raw,
    )
    p.add_argument("--version", action="version", version=f"symse3 {__version__}")
    sub = p.add_subparsers(dest="command", required=True,
                           metavar="{reproduce,bench,codegen,replay}")

    r = sub.add_parser("reproduce", help="make every figure and study of the paper, and the report",
                       description=_REPRODUCE_HELP, formatter_class=raw,
                       epilog=_REPRODUCE_EXAMPLES.format(steps=_step_names()))
    r.add_argument("--out", default="reproduction", metavar="DIR",
                   help="output folder (default: ./reproduction)")
    r.add_argument("--only", nargs="+", metavar="STEP",
                   help="run only the steps whose names start with these prefixes")
    r.add_argument("--quick", action="store_true", help="smaller studies (for smoke tests)")
    r.add_argument("--quiet", action="store_true",
                   help="no progress bars and no summary (errors are still printed)")
    r.add_argument("--jobs", type=_positive, default=min(2, os.cpu_count() or 1), metavar="N",
                   help="steps run at a time (default: 2, or 1 on one core); the steps that "
                        "time themselves or use every core always run alone")
    r.add_argument("--record", action="store_true",
                   help="also write the numbers into docs/data/reproduction.json (from a clone "
                        "of the repository, a full run in which every step is done: install the "
                        "test extra): the documentation's source of them")
    r.set_defaults(run=_reproduce)

    b = sub.add_parser("bench", help="run the benchmark scripts in bench/ and print their tables",
                       description=_BENCH_HELP, formatter_class=raw,
                       epilog=_BENCH_EXAMPLES.format(benches=_bench_names()))
    b.add_argument("--only", nargs="+", metavar="NAME",
                   help="run only the benchmarks whose names contain NAME")
    b.set_defaults(run=_bench)

    c = sub.add_parser("codegen", help="generate the controllers, dynamics and simulator in C",
                       description=_CODEGEN_HELP, formatter_class=raw, epilog=_CODEGEN_EXAMPLES)
    c.add_argument("--urdf", metavar="PATH",
                   help="URDF of the robot, at least 6 free joints from its root to the tip "
                   "(default: the shipped robot)")
    c.add_argument("--mjcf", metavar="PATH",
                   help="instead of --urdf: an MJCF file or a MuJoCo Menagerie robot folder")
    c.add_argument("--tip", metavar="FRAME",
                   help="end-effector frame (a link or frame name of the URDF; required with "
                   "--urdf)")
    c.add_argument("--lock", nargs="+", action="extend", metavar="JOINT=VALUE",
                   help="hold these joints at these values (m or rad); the joints off the "
                   "chain to the tip are locked anyway, at 0 clamped into their limits")
    c.add_argument("--base", choices=["planar"],
                   help="put a holonomic planar base (base_x, base_y, base_yaw) under the root")
    c.add_argument("--armature", metavar="A1,A2,...",
                   help="reflected motor inertia of each free joint, in order (default: 0; the "
                   "shipped robot: its motors')")
    c.add_argument("--gravity", metavar="GX,GY,GZ",
                   help="gravity in the world frame (default: 0,0,-9.81)")
    c.add_argument("--out", default="generated", metavar="DIR",
                   help="output folder (default: ./generated)")
    c.set_defaults(run=_codegen)

    v = sub.add_parser("replay", help="simulate the paper's run and write it as a 3D replay",
                       description="Simulate the paper's closed loop (symse3.sim.simulate) and "
                       "write it as one self-contained HTML file: the robot in 3D, the reference "
                       "and executed end-effector paths, play/pause, a time slider and the "
                       "speed (MeshCat's viewer, offline).", formatter_class=raw,
                       epilog="examples:\n  symse3 replay paper.html\n"
                       "  symse3 replay --controller joint --friction joint.html")
    v.add_argument("out", metavar="OUT.html", help="the file to write")
    v.add_argument("--controller", default="workspace-dynamic",
                   choices=["workspace-dynamic", "workspace-pinv", "joint"])
    v.add_argument("--plant", default="symse3", choices=["symse3", "mujoco"])
    v.add_argument("--friction", action="store_true",
                   help="Corke's joint friction on the arm (mobile_manipulator(friction=True))")
    v.add_argument("--duration", type=float, metavar="S", help="seconds (default: 6)")
    v.set_defaults(run=_replay)
    return p


def _replay(args) -> int:
    from symse3 import sim
    from symse3.robot import mobile_manipulator

    robot = mobile_manipulator(friction=args.friction)
    result = sim.simulate(robot, controller=args.controller, plant=args.plant,
                          duration=args.duration)
    print(f"wrote {result.replay(args.out)}")
    return 0


def main(argv=None) -> int:
    """Entry point of the ``symse3`` console script."""
    args = parser().parse_args(argv)
    try:
        return args.run(args)
    except KeyboardInterrupt:
        print("symse3: interrupted", file=sys.stderr)
        return 130
    except Exception as err:
        from symse3.codegen import CompileError, CompilerNotFound

        known = (UserError, CompilerNotFound, CompileError, ValueError, OSError)
        if not isinstance(err, known) or os.environ.get("SYMSE3_DEBUG"):
            raise
        print(f"symse3: error: {_one_line(err)}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
