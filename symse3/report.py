"""The reproduction report: every figure and study of ``symse3 reproduce`` in one document.

Each step of ``symse3.figures`` (a module ``figNN_*`` or ``study_*``) contributes a section: its title
(first line of the module docstring), its caption (the module's ``CAPTION``: what the paper shows
and what ours shows), its PNG figures, its CSV tables, and its key numbers (a JSON file of
``{name: value}`` written by the step). The report is written as Markdown and as standalone HTML
from the same data.
"""

from __future__ import annotations

import csv
import html
import importlib
import json
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Section", "section_for", "write"]


@dataclass
class Section:
    """What one step contributed to the report."""

    name: str
    title: str
    caption: str
    seconds: float
    images: list[Path] = field(default_factory=list)
    tables: list[Path] = field(default_factory=list)
    numbers: dict = field(default_factory=dict)


def section_for(name: str, paths: list[Path], seconds: float) -> Section:
    """Collect the report section of step ``name`` from the files it wrote."""
    module = importlib.import_module(f"symse3.figures.{name}")
    doc = (module.__doc__ or name).strip().splitlines()[0]
    numbers = {}
    for p in paths:
        if p.suffix == ".json":
            numbers.update(json.loads(p.read_text()))
    return Section(
        name=name,
        title=doc,
        caption=getattr(module, "CAPTION", "").strip(),
        seconds=seconds,
        images=[p for p in paths if p.suffix == ".png"],
        tables=[p for p in paths if p.suffix == ".csv"],
        numbers=numbers,
    )


def _read_table(path: Path, max_rows: int = 30) -> tuple[list[str], list[list[str]], int]:
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], rows[1:]
    return header, [[_fmt(c) for c in r] for r in body[:max_rows]], len(body)


def _fmt(cell: str) -> str:
    try:
        x = float(cell)
    except ValueError:
        return cell
    if x.is_integer() and abs(x) < 1e9:
        return str(int(x))
    return f"{x:.4g}"


def _fmt_number(value) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _markdown(sections: list[Section], out: Path, total: float) -> str:
    lines = ["# Reproduction report", "",
             "C. Altafini, *Geometric Motion Control for a Kinematically Redundant Robotic Chain: "
             "Application to a Holonomic Mobile Manipulator*, J. Robotic Systems 20(5), 2003.", "",
             f"Made by `symse3 reproduce` on {time.strftime('%Y-%m-%d %H:%M')} "
             f"({platform.machine()}, {platform.python_implementation()} "
             f"{platform.python_version()}), in {total:.0f} s.", ""]
    summary = [(s.name, k.removeprefix(s.name + "_"), v)
               for s in sections for k, v in s.numbers.items()]
    if summary:
        lines += ["## Key numbers", "", "| step | quantity | value |", "|---|---|---|"]
        lines += [f"| {t} | {k} | {_fmt_number(v)} |" for t, k, v in summary]
        lines.append("")
    for s in sections:
        lines += [f"## {s.title}", "", s.caption, "", f"*Step `{s.name}`, {s.seconds:.1f} s.*", ""]
        for img in s.images:
            lines += [f"![{img.stem}]({img.relative_to(out).as_posix()})", ""]
        for table in s.tables:
            header, body, n = _read_table(table)
            lines += [f"Table `{table.name}` ({n} rows" + (", first 30 shown" if n > 30 else "")
                      + "):", "", "| " + " | ".join(header) + " |",
                      "|" + "---|" * len(header)]
            lines += ["| " + " | ".join(r) + " |" for r in body]
            lines.append("")
    return "\n".join(lines) + "\n"


def _html(sections: list[Section], out: Path, total: float) -> str:
    e = html.escape
    parts = ["<!doctype html><html><head><meta charset='utf-8'><title>symse3 reproduction</title>",
             "<style>body{font-family:sans-serif;max-width:1000px;margin:auto;padding:1em}"
             "img{max-width:100%}table{border-collapse:collapse;font-size:85%}"
             "td,th{border:1px solid #ccc;padding:2px 6px}</style></head><body>",
             "<h1>Reproduction report</h1>",
             "<p>C. Altafini, <i>Geometric Motion Control for a Kinematically Redundant Robotic "
             "Chain: Application to a Holonomic Mobile Manipulator</i>, J. Robotic Systems 20(5), "
             f"2003.</p><p>Made by <code>symse3 reproduce</code> on "
             f"{e(time.strftime('%Y-%m-%d %H:%M'))} in {total:.0f} s.</p>"]
    summary = [(s.name, k.removeprefix(s.name + "_"), v)
               for s in sections for k, v in s.numbers.items()]
    if summary:
        parts.append("<h2>Key numbers</h2><table><tr><th>step</th><th>quantity</th>"
                     "<th>value</th></tr>")
        parts += [f"<tr><td>{e(t)}</td><td>{e(k)}</td><td>{e(_fmt_number(v))}</td></tr>"
                  for t, k, v in summary]
        parts.append("</table>")
    for s in sections:
        parts.append(f"<h2>{e(s.title)}</h2><p>{e(s.caption)}</p>"
                     f"<p><i>Step <code>{e(s.name)}</code>, {s.seconds:.1f} s.</i></p>")
        for img in s.images:
            parts.append(f"<p><img src='{e(img.relative_to(out).as_posix())}' "
                         f"alt='{e(img.stem)}'></p>")
        for table in s.tables:
            header, body, n = _read_table(table)
            parts.append(f"<p>Table <code>{e(table.name)}</code> ({n} rows)</p><table><tr>"
                         + "".join(f"<th>{e(h)}</th>" for h in header) + "</tr>")
            parts += ["<tr>" + "".join(f"<td>{e(c)}</td>" for c in r) + "</tr>" for r in body]
            parts.append("</table>")
    parts.append("</body></html>")
    return "\n".join(parts)


def write(sections: list[Section], out: Path, total_seconds: float) -> list[Path]:
    """Write ``out/report.md`` and ``out/report.html``; return their paths."""
    md, page = out / "report.md", out / "report.html"
    md.write_text(_markdown(sections, out, total_seconds))
    page.write_text(_html(sections, out, total_seconds))
    return [md, page]
