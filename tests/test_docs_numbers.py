"""Benchmark figures have one source: the data files the scripts write, inserted by the docs build.

``bench/_record.py`` writes ``docs/data/bench_<name>.json``; ``docs/_hooks/numbers.py`` puts its
tables and numbers into the pages. Here: every data file states its run's conditions, every
marker of every page resolves, and no page types a copy of a generated table row by hand (a row
with the label of a generated one and numbers: the copy that goes stale when the benchmark is
run again).
"""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parent.parent / "docs"
DATA = sorted((DOCS / "data").glob("bench_*.json"))
PAGES = sorted(p for p in DOCS.rglob("*.md") if "_" not in p.parts[-2][:1])


def _hook():
    spec = importlib.util.spec_from_file_location("numbers_hook", DOCS / "_hooks" / "numbers.py")
    module = importlib.util.module_from_spec(spec)
    pytest.importorskip("mkdocs")
    spec.loader.exec_module(module)
    return module


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def _label(cell: str) -> str:
    return re.sub(r"[`*]", "", cell).strip().lower()


def _tables(lines: list[str]):
    """(header labels, [(line number, cells)]) of each markdown table of ``lines``."""
    k = 0
    while k < len(lines) - 1:
        if lines[k].startswith("|") and set(lines[k + 1]) <= set("|-: ") and "-" in lines[k + 1]:
            header, rows, j = {_label(c) for c in _cells(lines[k])}, [], k + 2
            while j < len(lines) and lines[j].startswith("|"):
                rows.append((j + 1, _cells(lines[j])))
                j += 1
            yield header, rows
            k = j
        else:
            k += 1


def _generated() -> list[tuple[set, set, str]]:
    """(header labels, row labels, data file) of every generated table."""
    out = []
    for path in DATA:
        for table in json.loads(path.read_text())["tables"].values():
            for header, rows in _tables(table.splitlines()):
                out.append((header, {_label(cells[0]) for _, cells in rows}, path.name))
    return out


@pytest.mark.parametrize("path", DATA, ids=[p.stem for p in DATA])
def test_a_data_file_states_its_run(path):
    record = json.loads(path.read_text())
    for key in ("script", "date", "cpu", "cores", "load", "versions", "rounds", "ratio",
                "tables", "numbers"):
        assert record.get(key) not in (None, "", [], {}), f"{path.name}: no {key}"
    assert re.fullmatch(r"\d{4}-\d\d-\d\d \d\d:\d\d UTC", record["date"])
    assert (DOCS.parent / record["script"].split()[0]).is_file()
    for name, table in record["tables"].items():
        lines = table.splitlines()
        assert len(lines) >= 3 and set(lines[1]) <= set("|-: "), f"{path.name}: {name}"


def test_every_marker_of_every_page_resolves():
    hook = _hook()
    for page in PAGES:
        text = page.read_text()
        out = hook.render(text)
        assert "<!-- bench:" not in out and "{{ bench" not in out, page.name


def test_no_page_types_a_generated_row_by_hand():
    """A hand-typed table that shares two or more column names with a generated one, and a
    row label, is a copy of it."""
    generated, copies = _generated(), []
    for page in PAGES:
        for header, rows in _tables(page.read_text().splitlines()):
            for g_header, g_rows, source in generated:
                if len(header & g_header) < 2:
                    continue
                copies += [f"{page.relative_to(DOCS)}:{k} copies a row of {source}"
                           for k, cells in rows if _label(cells[0]) in g_rows
                           and any(re.search(r"\d", c) for c in cells[1:])]
    assert not copies, "\n".join(copies)


def test_the_hook_inserts_the_source_values(tmp_path):
    """A page's marker becomes exactly the recorded table, under its conditions line."""
    hook = _hook()
    record = json.loads((DOCS / "data" / "bench_dynamics.json").read_text())
    out = hook.render("x\n\n<!-- bench: dynamics main -->\n\nratio {{ bench dynamics "
                      "forward dynamics ratio :.1f }}x")
    assert record["tables"]["main"] in out and record["date"] in out and record["cpu"] in out
    assert out.endswith(f"ratio {record['numbers']['forward dynamics ratio']:.1f}x")
