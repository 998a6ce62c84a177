"""Benchmark, native anchor: generated C against Pinocchio's C++, both called from C++.

The other benchmarks compare our generated C with Pinocchio called from Python, the reference a
Python user has. This one removes Python from both sides: ``bench/native_anchor.cpp`` calls
Pinocchio's C++ (``pinocchio::exp6``, ``pinocchio::log6``, ``pinocchio::aba``, header-only,
compiled here) and our generated C (``se3.exp``, ``se3.log``, the robot's forward dynamics) in
the same C++ loop, in one process, on the same inputs (bench_se3's twists, bench_dynamics'
states of the 9-joint mobile manipulator), with the same compiler flags
(``-O3 -march=native``). It reports nanoseconds per evaluation (medians over rounds) and checks
that both sides computed the same results.

Pinocchio's headers and libraries come with the ``pin`` wheel (``site-packages/cmeel.prefix``),
Eigen's headers with the ``cmeel-eigen`` wheel (``pip install -e ".[bench]"``). Compiling
Pinocchio's templates takes about 4 minutes on 2 cores (the program is then cached), so
``symse3 bench`` runs this script only when asked: ``symse3 bench --only native`` or
``python bench/bench_native.py`` (``--quick``: fewer inputs and rounds).
"""

from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import _record  # bench/_record.py (the script's folder is on the path)
import casadi as ca
import numpy as np
import pinocchio as pin
from bench_se3 import random_twists

from symse3 import codegen, se3
from symse3.robot import mobile_manipulator

HERE = Path(__file__).resolve().parent
#: compile definitions of Pinocchio's CMake targets (pinocchio_headers, pinocchio_parsers)
DEFINES = ["BOOST_MPL_LIMIT_LIST_SIZE=30", "BOOST_MPL_LIMIT_VECTOR_SIZE=30",
           "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "BOOST_FUSION_INVOKE_MAX_ARITY=12",
           "NDEBUG", "EIGEN_NO_DEBUG"]
#: the anchor's sources (the timing loop first: at link time its inline functions are kept)
SOURCES = ["native_anchor.cpp", "native_model.cpp"]


def cmeel_prefix() -> Path:
    """The folder of Pinocchio's headers and libraries in the ``pin`` wheel."""
    prefix = next((p for p in Path(pin.__file__).parents if p.name == "cmeel.prefix"), None)
    if prefix is None or not (prefix / "include" / "pinocchio").is_dir():
        raise SystemExit(f"Pinocchio's C++ headers not found above {pin.__file__}")
    if not (prefix / "include" / "eigen3" / "Eigen").is_dir():
        raise SystemExit("Eigen's headers not found: pip install cmeel-eigen")
    return prefix


def build(functions) -> tuple[Path, float]:
    """Generate the C, compile it and the C++ anchor (cached by content, like
    ``codegen.build``); return the program and the build time (0 when cached)."""
    cxx = shutil.which(os.environ.get("CXX", "c++")) or shutil.which("g++")
    if cxx is None:
        raise SystemExit("no C++ compiler (c++ or g++; or set CXX)")
    prefix, cc = cmeel_prefix(), codegen.find_compiler()
    native = [f for f in codegen.compile_flags(cc) if f not in ("-fPIC", "-shared")]
    with tempfile.TemporaryDirectory() as tmp:
        c_tmp, h_tmp = codegen.generate(functions, "native_generated", Path(tmp))
        generated = c_tmp.read_bytes() + h_tmp.read_bytes()
    flags = " ".join([cc, cxx, *native, *DEFINES, codegen.native_target(cc), pin.__version__])
    key = b"".join([generated, *((HERE / f).read_bytes() for f in SOURCES), flags.encode()])
    folder = codegen.cache_dir() / f"native_anchor-{hashlib.sha256(key).hexdigest()[:16]}"
    exe = folder / "native_anchor"
    if exe.exists():
        return exe, 0.0
    t0 = time.perf_counter()
    folder.mkdir(parents=True, exist_ok=True)
    c_file, _ = codegen.generate(functions, "native_generated", folder)
    names = [f"-D{m}={f.name()}" for m, f in zip(("EXP_F", "LOG_F", "FD_F"), functions,
                                                  strict=True)]
    cxx_flags = ["-std=c++17", *native, *(f"-D{d}" for d in DEFINES), *names, f"-I{folder}",
                 f"-I{prefix / 'include'}", f"-I{prefix / 'include' / 'eigen3'}", "-w"]
    jobs = [[cc, *native, "-c", str(c_file), "-o", str(folder / "native_generated.o")]]
    jobs += [[cxx, *cxx_flags, *(["-O0"] if src == "native_model.cpp" else []), "-c",
              str(HERE / src), "-o", str(folder / src.replace(".cpp", ".o"))] for src in SOURCES]
    for proc in [subprocess.Popen(job) for job in jobs]:  # in parallel
        if proc.wait() != 0:
            raise SystemExit(f"compilation failed: {' '.join(proc.args)}")
    staged = folder / f"native_anchor.{os.getpid()}.tmp"
    objects = [str(folder / n) for n in ("native_anchor.o", "native_model.o",
                                          "native_generated.o")]
    lib = prefix / "lib"
    subprocess.run([cxx, *native, *objects, f"-L{lib}", "-lboost_serialization",
                    f"-Wl,-rpath,{lib}", "-o", str(staged)], check=True)
    os.replace(staged, exe)
    return exe, time.perf_counter() - t0


def inputs(path: Path, n_se3: int, n_dyn: int, robot, rng) -> None:
    """The binary input file of native_anchor.cpp (see its header)."""
    xi = random_twists(n_se3, rng)
    poses = np.asarray(se3.exp.function().map(n_se3)(xi))  # (4, 4 n): pose k in columns 4k..
    poses = poses.reshape(4, n_se3, 4).transpose(1, 2, 0)  # (n, column, row): column-major
    q = robot.random_configurations(n_dyn, rng)
    dq, tau = rng.normal(0.0, 1.0, (n_dyn, robot.nq)), rng.normal(0.0, 20.0, (n_dyn, robot.nq))
    with path.open("wb") as fh:
        fh.write(np.array([n_se3, n_dyn, robot.nq], dtype=np.int64).tobytes())
        for a in (xi.T, poses, q, dq, tau):
            fh.write(np.ascontiguousarray(a, dtype=np.float64).tobytes())


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer inputs and rounds")
    args = parser.parse_args(argv)
    n_se3, n_dyn, rounds = (10_000, 1_000, 5) if args.quick else (100_000, 10_000, 11)
    run = _record.Run("native", "Pinocchio's C++ time per evaluation / our generated C's, both "
                      "called from the same C++ loop", f"medians of {rounds} rounds")
    robot = mobile_manipulator()
    functions = [se3.exp.function(), se3.log.function(), robot.function("forward_dynamics")]
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        exe, build_s = build(functions)
        inputs(folder / "inputs.bin", n_se3, n_dyn, robot, np.random.default_rng(0))
        robot.pin_model.saveToText(str(folder / "model.txt"))
        load = os.getloadavg()[0]
        out = subprocess.run([str(exe), str(folder / "model.txt"), str(folder / "inputs.bin"),
                              str(rounds)], check=True, capture_output=True, text=True).stdout
    rows = [line.split("\t") for line in out.strip().splitlines()]
    times = {(op, impl): float(v) for op, impl, v in rows if "difference" not in impl}
    diffs = {op: (impl, float(v)) for op, impl, v in rows if "difference" in impl}
    print(f"Native anchor: generated C and Pinocchio {pin.__version__} C++ called from one C++ "
          f"loop; {n_se3:,} SE(3) inputs, {n_dyn:,} states of {robot!r}; medians of {rounds} "
          f"rounds; casadi {ca.__version__}; build {build_s:.0f} s; load average {load:.1f} -> "
          f"{os.getloadavg()[0]:.1f}")
    print("| operation | generated C [ns] | Pinocchio C++ [ns] | Pinocchio / generated C | "
          "largest difference |")
    print("|---|---:|---:|---:|---:|")
    names = {"exp": "SE(3) exp (pinocchio::exp6)", "log": "SE(3) log (pinocchio::log6)",
             "aba": "forward dynamics, 9 joints (pinocchio::aba)"}
    table = []
    for op, label in names.items():
        ours = times[(op, "generated C")]
        ref = next(v for (o, impl), v in times.items() if o == op and impl.startswith("pin"))
        kind, diff = diffs[op]
        table.append([label, f"{ours:,.1f}", f"{ref:,.1f}", f"{ref / ours:.2g}x",
                      f"{diff:.1e}{' (relative)' if 'rel' in kind else ''}"])
        print("| " + " | ".join(table[-1]) + " |")
        run.numbers[f"{op} ratio"] = ref / ours
        run.numbers[f"{op} C ns"] = ours
    run.tables["main"] = _record.markdown(
        ["operation", "generated C [ns]", "Pinocchio C++ [ns]", "Pinocchio / generated C",
         "largest difference"], table)
    run.save(args.quick)


if __name__ == "__main__":
    main()
