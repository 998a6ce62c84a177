"""MkDocs hook: measured numbers come from their data files, never typed into a page.

The benchmark scripts write ``docs/data/bench_<name>.json`` (``bench/_record.py``): their
tables, key numbers and the conditions of the run. In a page,

* ``<!-- bench: NAME TABLE -->`` becomes that table, under a line with the run's conditions
  (date, CPU, cores, load, rounds, and what every ratio divides by what);
* ``{{ bench NAME KEY }}`` (or ``{{ bench NAME KEY :FORMAT }}``, a Python format spec, default
  ``.3g``, or ``s2``/``s3``: that many significant digits without an exponent for large
  numbers, 127 rather than 1.3e+02) becomes one number of it;

The reproduction writes ``docs/data/reproduction.json`` (``symse3 reproduce --record``: every
step's numbers and the run's conditions); ``{{ repro STEP | KEY }}`` (or ``... :FORMAT }}``)
becomes one of them, ``{{ repro conditions }}`` the run's conditions.

An unknown file, table or key fails the build (the site is built with ``--strict``), so a page
cannot quote a number that no run measured; ``tests/test_docs_numbers.py`` checks that no page
types a benchmark figure by hand.
"""

from __future__ import annotations

import functools
import json
import re
from pathlib import Path

from mkdocs.exceptions import PluginError

DATA = Path(__file__).resolve().parents[1] / "data"
TABLE = re.compile(r"<!-- bench: (\w+) (\w+) -->")
NUMBER = re.compile(r"\{\{ bench (\w+) ([^}:]+?)(?: :([^}]+))? \}\}")
REPRO = re.compile(r"\{\{ repro (?:conditions|(\w+) \| (.+?)(?: :([^ }]+))?) \}\}")


def _format(value, spec: str | None) -> str:
    if spec in ("s2", "s3"):
        digits = int(spec[1])
        return f"{value:,.0f}" if abs(value) >= 10**digits else f"{value:.{digits}g}"
    return format(value, spec or ".3g")


@functools.cache
def record(name: str) -> dict:
    path = DATA / f"bench_{name}.json"
    if not path.is_file():
        raise PluginError(f"no benchmark data {path.name}: run python bench/bench_{name}.py")
    return json.loads(path.read_text())


def conditions(name: str) -> str:
    r = record(name)
    lo, hi = r["load"]
    return (f"*Measured by `{r['script']}` on {r['date']}, {r['cpu']}, {r['cores']} cores, load "
            f"average {lo:g} at the start and {hi:g} at the end, {r['seconds']:g} s; "
            f"{r['rounds']}. Ratio: {r['ratio']}.*")


def number(name: str, key: str, spec: str | None = None) -> str:
    r = record(name)
    if key not in r["numbers"]:
        raise PluginError(f"bench_{name}.json has no number {key!r}; it has "
                          f"{', '.join(r['numbers'])}")
    return _format(r["numbers"][key], spec)


def table(name: str, which: str) -> str:
    r = record(name)
    if which not in r["tables"]:
        raise PluginError(f"bench_{name}.json has no table {which!r}; it has "
                          f"{', '.join(r['tables'])}")
    return f"{conditions(name)}\n\n{r['tables'][which]}"


@functools.cache
def reproduction() -> dict:
    path = DATA / "reproduction.json"
    if not path.is_file():
        raise PluginError(f"no {path.name}: run symse3 reproduce --record from the repository")
    return json.loads(path.read_text())


def repro(step: str | None, key: str | None, spec: str | None) -> str:
    r = reproduction()
    if step is None:
        lo, hi = r["load"]
        return (f"*Measured by `{r['command']}` on {r['date']} (commit {r['commit']}), "
                f"{r['cpu']}, {r['cores']} cores, load average {lo:.2f} at the start and "
                f"{hi:.2f} at the end.*")
    numbers = r["steps"].get(step)
    if numbers is None:
        raise PluginError(f"reproduction.json has no step {step!r}")
    if key not in numbers:
        raise PluginError(f"reproduction.json, step {step}: no number {key!r}")
    return _format(numbers[key], spec)


def render(markdown: str) -> str:
    """The page with its markers replaced (module docstring)."""
    markdown = TABLE.sub(lambda m: table(m.group(1), m.group(2)), markdown)
    markdown = NUMBER.sub(lambda m: number(m.group(1), m.group(2).strip(), m.group(3)),
                          markdown)
    return REPRO.sub(lambda m: repro(m.group(1), m.group(2) and m.group(2).strip(),
                                     m.group(3)), markdown)


def on_page_markdown(markdown, page, config, files):
    record.cache_clear()   # a rebuild (mkdocs serve) reads new runs
    reproduction.cache_clear()
    return render(markdown)
