"""symse3.codegen: generated C agrees with SX evaluation; cache; concurrent builds; errors."""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import stat
import time
import zlib

import casadi as ca
import numpy as np
import pytest
from conftest import C_FUNCTIONS

from symse3 import codegen, se3, so3

AXIS = np.array([1.0, 2.0, 3.0]) / np.sqrt(14.0)
P = np.array([0.7, -1.2, 0.4])


def _inputs(kind_shape: tuple[int, int], rng) -> list[tuple[str, np.ndarray]]:
    """Random and singular inputs (angle 0, 1e-12, pi, exact half-turn) for one input shape."""
    angles = [("0", 0.0), ("1e-12", 1e-12), ("pi", np.pi)] + [
        (f"random{i}", a) for i, a in enumerate(rng.uniform(0, np.pi, 8))]
    out = []
    for label, theta in angles:
        axis = rng.normal(size=3) if label.startswith("random") else AXIS
        w = theta * axis / np.linalg.norm(axis)
        xi = np.concatenate([w, rng.normal(size=3) if label.startswith("random") else P])
        out.append((label, {(3, 1): w, (6, 1): xi, (3, 3): so3.exp(w), (4, 4): se3.exp(xi)}
                    [kind_shape]))
    half_turn = 2 * np.outer(AXIS, AXIS) - np.eye(3)
    if kind_shape == (3, 3):
        out.append(("half-turn", half_turn))
    if kind_shape == (4, 4):
        out.append(("half-turn", se3.pose(half_turn, P)))
    return out


@pytest.mark.parametrize("name", list(C_FUNCTIONS))
def test_generated_c_matches_sx_evaluation(name, clib):
    f = C_FUNCTIONS[name].function()
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    for label, x in _inputs(f.size_in(0), rng):
        sx = f(x).full()
        c = clib[name](x).full()
        assert np.all(np.isfinite(c)), f"{name}: non-finite C output at {label}"
        err = np.max(np.abs(c - sx))
        assert err <= 1e-14, f"{name}: C vs SX differ by {err:.3g} at {label}"


def test_compiled_library_exposes_files_and_functions(clib):
    assert clib.c_file.is_file() and clib.header.is_file() and clib.library.is_file()
    header = clib.header.read_text()
    for name in C_FUNCTIONS:
        assert name in clib and f"int {name}(" in header
    assert clib.se3_exp is clib["se3_exp"]
    assert sorted(clib) == sorted(C_FUNCTIONS)
    with pytest.raises(AttributeError):
        _ = clib.no_such_function


def test_map_of_generated_c_matches_columnwise_evaluation(tmp_path):
    """A batch (f.map) in C gives each column's value: what bench/bench_se3.py times."""
    f = se3.log.function()
    xs = [se3.exp(np.r_[t * AXIS, P]) for t in (0.0, 1e-9, 0.5, 3.0, np.pi)]
    lib = codegen.build([f.map(len(xs))], "test_map", directory=tmp_path)
    out = lib[f.map(len(xs)).name()](np.hstack(xs)).full()
    for k, g in enumerate(xs):
        np.testing.assert_allclose(out[:, k], se3.log(g), rtol=0, atol=1e-15)


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("SYMSE3_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


def test_cache_hit_does_not_recompile(fresh_cache):
    f = so3.exp.function()
    first = codegen.build([f], "cached")
    mtime = first.library.stat().st_mtime_ns
    assert first.library.parent.parent == fresh_cache
    second = codegen.build([f], "cached")
    assert second.library == first.library
    assert second.library.stat().st_mtime_ns == mtime  # not rebuilt: the same file, untouched
    np.testing.assert_allclose(second["so3_exp"]([0.1, 0.2, 0.3]).full(), so3.exp([0.1, 0.2, 0.3]))
    # a different function is a different cache entry
    other = codegen.build([so3.log.function()], "cached")
    assert other.library != first.library


def _build_in_child(cache, barrier, queue):
    """Run in a spawned process: build the same library as its sibling, at the same moment."""
    os.environ["SYMSE3_CACHE"] = cache
    from symse3 import codegen as cg
    from symse3 import se3 as group

    f = group.log.function()
    barrier.wait(timeout=60)
    try:
        lib = cg.build([f], "concurrent")
        xi = lib["se3_log"](group.exp([0.1, -0.2, 0.3, 1.0, 2.0, 3.0])).full().ravel()
        queue.put(("ok", str(lib.library), xi.tolist()))
    except Exception as err:  # reported to the parent, which fails the test
        queue.put(("error", repr(err), None))


def test_two_processes_building_at_once_both_succeed(tmp_path):
    ctx = multiprocessing.get_context("spawn")
    barrier, queue = ctx.Barrier(2), ctx.Queue()
    procs = [ctx.Process(target=_build_in_child, args=(str(tmp_path), barrier, queue))
             for _ in range(2)]
    for p in procs:
        p.start()
    results = [queue.get(timeout=120) for _ in procs]
    for p in procs:
        p.join(timeout=60)
        assert p.exitcode == 0
    assert [r[0] for r in results] == ["ok", "ok"], results
    assert results[0][1] == results[1][1]
    for r in results:
        np.testing.assert_allclose(r[2], [0.1, -0.2, 0.3, 1.0, 2.0, 3.0], atol=1e-14)
    leftovers = [p.name for p in tmp_path.rglob("*") if ".tmp" in p.name]
    assert not leftovers, leftovers


def test_missing_compiler_says_how_to_install(fresh_cache, monkeypatch, tmp_path):
    f = so3.exp.function()
    monkeypatch.setenv("CC", "/nonexistent/cc")
    with pytest.raises(codegen.CompilerNotFound, match="apt-get install gcc"):
        codegen.build([f], "nocc")
    monkeypatch.delenv("CC")
    empty = tmp_path / "empty-bin"
    empty.mkdir()
    monkeypatch.setenv("PATH", str(empty))
    with pytest.raises(codegen.CompilerNotFound, match="no C compiler found.*Install one"):
        codegen.build([f], "nocc")


def test_compile_error_carries_the_compilers_message(fresh_cache, monkeypatch, tmp_path):
    script = tmp_path / "failing-cc"
    script.write_text("#!/bin/sh\necho 'failing-cc: error: refusing to compile' >&2\nexit 1\n")
    script.chmod(script.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setenv("CC", str(script))
    with pytest.raises(codegen.CompileError, match="refusing to compile"):
        codegen.build([so3.exp.function()], "badcc")


def test_bad_flag_surfaces_the_real_compiler_message(fresh_cache, monkeypatch):
    monkeypatch.setattr(codegen.compiler, "CFLAGS", [*codegen.CFLAGS, "-fno-such-flag-symse3"])
    with pytest.raises(codegen.CompileError, match="no-such-flag-symse3") as err:
        codegen.build([so3.exp.function()], "badflag")
    assert "unrecognized" in str(err.value) or "unknown" in str(err.value)


def test_native_build_is_keyed_by_the_cpu_and_can_be_turned_off(fresh_cache, monkeypatch):
    """-march=native libraries are cached per resolved CPU target, so a cache shared between
    machines never loads a library built for another CPU; native=False builds a portable one."""
    f = so3.exp.function()
    cc = codegen.find_compiler()
    if not codegen.native_target(cc):
        pytest.skip(f"{cc} has no -march=native")
    native = codegen.build([f], "keyed")
    portable = codegen.build([f], "keyed", native=False)
    assert codegen.NATIVE in codegen.compile_flags(cc)
    assert codegen.NATIVE not in codegen.compile_flags(cc, native=False)
    monkeypatch.setattr(codegen, "native_target", lambda cc: "-march=some-other-cpu")
    other_cpu = codegen.build([f], "keyed")
    assert len({native.library, portable.library, other_cpu.library}) == 3
    x = ca.DM([0.3, -2.0, 1.1])
    for lib in (native, portable):
        assert np.max(np.abs(lib[f.name()](x).full() - so3.exp(x.full().ravel()))) < 1e-14


def test_compiler_without_march_native_still_builds(fresh_cache, monkeypatch, tmp_path):
    """A compiler that rejects -march=native (some clang targets) gets the portable flags."""
    real = codegen.find_compiler()
    script = tmp_path / "picky-cc"
    script.write_text("#!/bin/sh\nfor a in \"$@\"; do [ \"$a\" = -march=native ] && "
                      "{ echo 'picky-cc: unsupported -march=native' >&2; exit 1; }; done\n"
                      f"exec {real} \"$@\"\n")
    script.chmod(script.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setenv("CC", str(script))
    assert codegen.NATIVE not in codegen.compile_flags(str(script))
    lib = codegen.build([so3.exp.function()], "picky")
    assert np.allclose(lib[so3.exp.function().name()](ca.DM([0.0, 0.0, 1.0])).full(),
                       so3.exp([0.0, 0.0, 1.0]))


def test_a_compiler_without_a_flag_gets_the_others(fresh_cache, monkeypatch, tmp_path):
    """-fno-semantic-interposition (inlining in the batch loops) is used only where the compiler
    accepts it; a compiler that refuses it still builds."""
    real = codegen.find_compiler()
    script = tmp_path / "old-cc"
    script.write_text("#!/bin/sh\nfor a in \"$@\"; do [ \"$a\" = -fno-semantic-interposition ] "
                      "&& { echo 'old-cc: unknown option' >&2; exit 1; }; done\n"
                      f"exec {real} \"$@\"\n")
    script.chmod(script.stat().st_mode | stat.S_IEXEC)
    assert codegen.NO_INTERPOSITION in codegen.compile_flags(real)
    assert codegen.NO_INTERPOSITION not in codegen.compile_flags(str(script))
    monkeypatch.setenv("CC", str(script))
    f = codegen.batch(so3.exp.function(), "old_cc")
    (out,) = f.evaluate(1, [np.array([[0.0, 0.0, 1.0]])], [3])
    assert np.allclose(out.reshape(3, 3).T, so3.exp([0.0, 0.0, 1.0]))


def test_build_rejects_bad_arguments():
    with pytest.raises(ValueError, match="casadi.Function"):
        codegen.build([], "empty")
    with pytest.raises(ValueError, match="casadi.Function"):
        codegen.build(["not a function"], "bad")
    with pytest.raises(ValueError, match="C identifier"):
        codegen.build(so3.exp.function(), "not-an-identifier")


def test_time_c_reports_a_time(fresh_cache):
    """time_c compiles its harness and returns a positive, finite time (how fast: bench/)."""
    x = ca.DM([0.1, 0.2, 0.3])
    t = codegen.time_c(so3.exp.function(), [x], inner=1000, repeats=5)
    assert np.isfinite(t) and t > 0


def test_large_sources_compile_at_a_lower_optimisation_level():
    """Above codegen.LARGE_SOURCE bytes -O3 is replaced (minutes of gcc for ~10 % speed); the
    flags are part of the cache key, so the two builds never share a library."""
    cc = codegen.find_compiler()
    small, large = (codegen.compile_flags(cc, source_bytes=n)
                    for n in (codegen.LARGE_SOURCE, codegen.LARGE_SOURCE + 1))
    assert "-O3" in small and codegen.LARGE_OPT not in small
    assert codegen.LARGE_OPT in large and "-O3" not in large
    assert [f for f in small if f != "-O3"] == [f for f in large if f != codegen.LARGE_OPT]


def test_cached_finds_an_optimised_library_without_compiling(fresh_cache, monkeypatch):
    """codegen.cached: None (and nothing compiled or written) until build has put the
    optimised library in the cache; then that library, loaded, with the same values; None
    again when the cached library is damaged, or for a quick build's -O0 library."""
    f = se3.exp.function()
    x = ca.DM([0.3, -2.0, 1.1, 0.5, 0.2, -0.7])
    with monkeypatch.context() as m:
        m.setattr(codegen, "_compile", lambda *args: pytest.fail("compiled"))
        assert codegen.cached([f], "lookup") is None
    assert not list(fresh_cache.glob("lookup-*"))
    built = codegen.build([f], "lookup")
    found = codegen.cached(f, "lookup")
    assert found.library == built.library and found.c_file == built.c_file
    assert np.max(np.abs(found[f.name()](x).full() - f(x).full())) < 1e-14
    damaged = built.library.with_suffix(".damaged")   # a new file: the loaded one stays mapped
    damaged.write_bytes(built.library.read_bytes()[:1000])
    damaged.replace(built.library)
    assert codegen.cached([f], "lookup") is None
    monkeypatch.setattr(codegen, "QUICK_SOURCE", 0)
    monkeypatch.setattr(codegen, "_optimise_later", lambda *args: True)   # never lands
    g = so3.exp.function()
    assert codegen.build([g], "lookup_quick", quick=True).optimised is not None
    assert codegen.cached([g], "lookup_quick") is None


def test_quick_build_serves_now_and_leaves_the_optimised_one_to_the_background(
        fresh_cache, monkeypatch):
    """build(quick=True) with no optimised library in the cache: a -O0 library now (the same
    values), the optimised library compiled by a background process; the next quick build
    loads that one without compiling anything."""
    monkeypatch.setattr(codegen, "QUICK_SOURCE", 0)
    with codegen.optimised():           # for timed code: no quick build
        assert codegen.build([so3.exp.function()], "timed", quick=True).optimised is None
    assert len(list(fresh_cache.glob("timed-*"))) == 1
    f = se3.exp.function()
    x = ca.DM([0.3, -2.0, 1.1, 0.5, 0.2, -0.7])
    quick = codegen.build([f], "tiered", quick=True)
    assert np.max(np.abs(quick[f.name()](x).full() - f(x).full())) < 1e-14
    assert len(list(fresh_cache.glob("tiered-*"))) == 2   # the quick entry and the optimised one
    assert quick.optimised is not None and quick.optimised != quick.library

    def libraries():
        return list(fresh_cache.glob("tiered-*/tiered-*.so"))

    deadline = time.monotonic() + 120
    while len(libraries()) < 2:
        assert time.monotonic() < deadline, "the background compile did not finish"
        time.sleep(0.2)
    monkeypatch.setattr(codegen, "_compile", lambda *args: pytest.fail("compiled again"))
    good, damaged = quick.optimised.read_bytes(), dataclasses.replace(quick)
    quick.optimised.write_bytes(good[:1000])          # damaged: the quick build goes on serving
    assert damaged.upgraded() is None and damaged.optimised is None   # and is not asked again
    quick.optimised.write_bytes(good)
    target = quick.optimised
    upgraded = quick.upgraded()       # this process moves to the optimised library
    assert upgraded.library == target and upgraded.c_file.is_file()
    assert quick.optimised is None and quick.upgraded() is None     # asked once
    assert np.max(np.abs(upgraded[f.name()](x).full() - f(x).full())) < 1e-14
    again = codegen.build([f], "tiered", quick=True)
    assert again.library != quick.library and again.library == upgraded.library
    assert again.library == codegen.build([f], "tiered").library   # the optimised one
    assert again.optimised is None and again.upgraded() is None
    assert np.max(np.abs(again[f.name()](x).full() - f(x).full())) < 1e-14


def test_quick_flags_and_a_small_source(fresh_cache):
    """quick=True compiles at QUICK_OPT, and only sources above QUICK_SOURCE bytes: below, one
    optimised library."""
    cc = codegen.find_compiler()
    assert codegen.QUICK_OPT in codegen.compile_flags(cc, quick=True)
    assert codegen.QUICK_OPT not in codegen.compile_flags(cc, source_bytes=10**7)
    f = so3.exp.function()
    assert codegen.build([f], "small", quick=True).library == codegen.build([f], "small").library
    assert len(list(fresh_cache.glob("small-*"))) == 1
