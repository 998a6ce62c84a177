"""The reproduction report of ``symse3 reproduce``: a verdict, the figures, the numbers.

Each step of :mod:`symse3.figures` (a module ``figNN_*`` or ``study_*``) writes its files (PNG and
PDF figures, a GIF, CSV tables, and a JSON file of the numbers it measured) and declares, next
to its code,

* ``CAPTION``: what the paper shows and what ours shows;
* ``NUMBERS``: ``{key: (label, unit)}``, how each measured number is shown (the key without the
  step's prefix, as in the JSON);
* ``CLAIMS``: a list of :class:`Claim`, the paper's statements (and the study's results) that
  the step reproduces, each with the measured number that tests it and the criterion.

The report (``report.md`` and ``report.html`` from the same data) opens with the verdict table,
one row per claim, computed from the numbers just measured; then every figure with its caption
and its files; then every number, grouped per step, with its label and unit. Adding a figure
means adding a module with these three declarations; nothing here changes.

Examples
--------
A step module declares, next to its ``make``:

>>> NUMBERS = {"straightness": ("largest distance from the line", "m")}
>>> CLAIMS = [Claim("the path is a straight line", "Section 6.2.1, Figure 2",
...                 key="fig02_aligned_straightness", at_most=1e-9)]
>>> CLAIMS[0].check({"fig02_aligned_straightness": 1.4e-17})
(1.4e-17, True)
"""

from __future__ import annotations

import csv
import html
import importlib
import json
import math
import platform
import re
import time
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Claim", "Section", "section_for", "verdicts", "write"]

#: rows of a CSV table shown in the report (the rest is in the linked file)
MAX_ROWS = 30
#: units read from a key's suffix when a step does not label the number
_SUFFIX_UNITS = {"_mm": "mm", "_deg": "deg", "_s": "s", "_Nm": "N m", "_N": "N", "_m": "m",
                 "_rad": "rad", " [mm]": "mm", " [m]": "m", " [rad]": "rad"}


@dataclass(frozen=True)
class Claim:
    """One row of the verdict: a statement, the number of ours that tests it, the criterion.

    ``key`` names a number measured by a step: its full key in the step's JSON (numbers of other
    steps may be named too). With ``per`` the claim tests the ratio ``key / per``. The claim
    passes when the value lies within ``[at_least, at_most]`` (either bound may be omitted).
    ``quick=False`` marks a criterion that holds for the paper's setting only: a quick run
    (shorter runs, fewer cases) reports it as not checked.

    Parameters
    ----------
    claim : str
        What is reproduced, in a few words.
    paper : str
        The paper's value or statement (with its figure, equation or section), or why there is
        none.
    key : str
        The full JSON key of the measured number.
    at_most, at_least : float, optional
        The criterion (at least one).
    per : str, optional
        The full key of the number to divide by.
    quick : bool
        Whether the criterion applies to a quick run.

    Raises
    ------
    ValueError
        Neither at_most nor at_least given.

    Examples
    --------
    >>> c = Claim("straight line", "Section 6.2.1", key="a", at_most=1e-9)
    >>> c.check({"a": 3e-17})
    (3e-17, True)
    >>> Claim("halved", "ours", key="a", per="b", at_most=0.5).check({"a": 1.0, "b": 4.0})
    (0.25, True)
    >>> Claim("x", "ours", key="missing", at_least=1.0).check({})
    (None, None)
    """

    claim: str
    paper: str
    key: str
    at_most: float | None = None
    at_least: float | None = None
    per: str | None = None
    quick: bool = True

    def __post_init__(self):
        if self.at_most is None and self.at_least is None:
            raise ValueError(f"claim {self.claim!r}: give at_most, at_least or both")

    def check(self, numbers: dict) -> tuple[float | None, bool | None]:
        """``(value, passed)``: the measured value (a ratio with ``per``) and whether it meets
        the criterion; ``(None, None)`` when a number it needs was not measured.

        Parameters
        ----------
        numbers : dict of str to number
            Every number measured in the run, by full key.

        Returns
        -------
        tuple
            ``(value, passed)``, ``(None, None)`` if not measured (or a ratio over 0).
        """
        value = numbers.get(self.key)
        if self.per is not None:
            ref = numbers.get(self.per)
            value = None if value is None or ref in (None, 0) else value / ref
        if not isinstance(value, int | float) or isinstance(value, bool) or math.isnan(value):
            return None, None
        ok = ((self.at_most is None or value <= self.at_most)
              and (self.at_least is None or value >= self.at_least))
        return float(value), ok


@dataclass
class Section:
    """What one step contributed to the report.

    Attributes
    ----------
    name : str
        The step's module name (``fig02_aligned``).
    title, caption : str
        The module docstring's first line and ``CAPTION``.
    seconds : float
        Wall time of the step (s).
    images, tables, files : list of pathlib.Path
        PNG and GIF figures, CSV tables, every file the step wrote.
    numbers : dict
        The step's measured numbers (its JSON).
    labels : dict of str to (str, str)
        ``NUMBERS``: label and unit by key without the step prefix.
    claims : list of Claim
        ``CLAIMS``.

    Examples
    --------
    >>> s = Section("fig05_sample_and_hold", "Figure 5: sample and hold", "", 1.0,
    ...             labels={"dt": ("sampling interval", "s")})
    >>> s.short, s.label("fig05_dt"), s.label("fig05_error_mm")
    ('Figure 5', ('sampling interval', 's'), ('error', 'mm'))
    """

    name: str
    title: str
    caption: str
    seconds: float
    images: list[Path] = field(default_factory=list)
    tables: list[Path] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)
    numbers: dict = field(default_factory=dict)
    labels: dict = field(default_factory=dict)
    claims: list[Claim] = field(default_factory=list)

    @property
    def short(self) -> str:
        """"Figure 2", "Study", ...: the title up to its colon.

        Returns
        -------
        str
        """
        return self.title.split(":")[0]

    def label(self, key: str) -> tuple[str, str]:
        """(label, unit) of one of this step's numbers (full key).

        Parameters
        ----------
        key : str
            A full key of the step's numbers.

        Returns
        -------
        tuple of str
            ``(label, unit)``: from ``NUMBERS``, else the key without its prefix with the unit read
            from a suffix such as ``_mm`` or ``" [m]"`` (unit ``""`` if none).
        """
        prefixes = (f"{self.name}_", f"{self.name}: ", f"{self.name.split('_')[0]}_")
        short = next((key[len(p):] for p in prefixes if key.startswith(p)), key)
        if short in self.labels:
            return self.labels[short]
        for suffix, unit in _SUFFIX_UNITS.items():
            if short.endswith(suffix):
                return short.removesuffix(suffix).replace("_", " "), unit
        return short.replace("_", " "), ""


def section_for(name: str, paths: list[Path], seconds: float) -> Section:
    """Collect the report section of step ``name`` from the files it wrote and the module's
    ``CAPTION``, ``NUMBERS`` and ``CLAIMS``.

    Parameters
    ----------
    name : str
        A step of :func:`symse3.figures.steps`.
    paths : list of pathlib.Path
        The files the step wrote (its ``make`` return value).
    seconds : float
        Its wall time (s).

    Returns
    -------
    Section

    Raises
    ------
    ModuleNotFoundError
        No such step.

    Examples
    --------
    >>> section = section_for("fig02_aligned", [], 0.0)   # the files the step wrote: none yet
    >>> section.short, len(section.claims), [v.result for v in verdicts([section])]
    ('Figure 2', 3, ['not run', 'not run', 'not run'])
    """
    module = importlib.import_module(f"symse3.figures.{name}")
    numbers = {}
    for p in paths:
        if p.suffix == ".json":
            numbers.update(json.loads(p.read_text()))
    return Section(
        name=name,
        title=(module.__doc__ or name).strip().splitlines()[0],
        caption=" ".join(getattr(module, "CAPTION", "").split()),
        seconds=seconds,
        images=[p for p in paths if p.suffix in (".png", ".gif")],
        tables=[p for p in paths if p.suffix == ".csv"],
        files=sorted(paths, key=lambda p: (p.suffix, p.name)),
        numbers=numbers,
        labels=dict(getattr(module, "NUMBERS", {})),
        claims=list(getattr(module, "CLAIMS", [])),
    )


@dataclass(frozen=True)
class Verdict:
    """A claim evaluated: what the verdict table shows.

    Attributes
    ----------
    step : Section
        The section that declared the claim.
    claim : Claim
    ours : str
        The measured value with its unit (and, for a ratio, both numbers).
    criterion : str
        The criterion in words.
    result : str
        ``"pass"``, ``"FAIL"``, ``"not run"`` or ``"not checked (quick run)"``.
    """

    step: Section
    claim: Claim
    ours: str
    criterion: str
    result: str  # "pass", "FAIL", "not run", "not checked (quick run)"


def _value(x, unit: str = "") -> str:
    if x is None:
        return "not reached"
    if isinstance(x, bool) or not isinstance(x, int | float):
        text = ", ".join(f"{v:g}" for v in x) if isinstance(x, list) else str(x)
    else:
        text = f"{x:.3g}" if isinstance(x, float) else str(x)
    return f"{text} {unit}".strip()


def verdicts(sections: list[Section], quick: bool = False) -> list[Verdict]:
    """Every claim of every section, evaluated on the numbers of all sections.

    Parameters
    ----------
    sections : list of Section
        The steps of the run; claims may name numbers of any of them.
    quick : bool
        A quick run: claims with ``quick=False`` are not checked.

    Returns
    -------
    list of Verdict
        In the order of the sections and their claims.

    Examples
    --------
    >>> s = Section("fig99_demo", "Figure 99: demo", "", 0.0, numbers={"fig99_demo_err_m": 2e-12},
    ...             claims=[Claim("exact", "Section 9", key="fig99_demo_err_m", at_most=1e-9)])
    >>> v = verdicts([s])[0]
    >>> v.ours, v.criterion, v.result
    ('2e-12 m', 'err ≤ 1e-09 m', 'pass')
    """
    numbers = {k: v for s in sections for k, v in s.numbers.items()}
    owner = {k: s for s in sections for k in s.numbers}
    out = []
    for s in sections:
        for c in s.claims:
            label, unit = owner[c.key].label(c.key) if c.key in owner else (c.key, "")
            value, ok = c.check(numbers)
            bounds = [f"≥ {c.at_least:.6g}" if c.at_least is not None else "",
                      f"≤ {c.at_most:.6g}" if c.at_most is not None else ""]
            bound = " and ".join(b for b in bounds if b)
            if c.per is None:
                ours, criterion = _value(value, unit), f"{label} {bound} {unit}".strip()
            else:
                per_label, per_unit = (owner[c.per].label(c.per) if c.per in owner
                                       else (c.per, ""))
                if per_label == label:  # the same quantity of two steps
                    label, per_label = (f"{label} ({owner[k].short})" for k in (c.key, c.per))
                ours = (f"{_value(value)} = {_value(numbers.get(c.key), unit)} / "
                        f"{_value(numbers.get(c.per), per_unit)}" if value is not None else "")
                criterion = f"ratio {bound}: {label} / {per_label}"
            if ok is None:
                result = "not run"
            elif quick and not c.quick:
                result = "not checked (quick run)"
            else:
                result = "pass" if ok else "FAIL"
            out.append(Verdict(s, c, ours, criterion, result))
    return out


def _read_table(path: Path) -> tuple[list[str], list[list[str]], int]:
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], rows[1:]
    return header, [[_fmt(c) for c in r] for r in body[:MAX_ROWS]], len(body)


def _fmt(cell: str) -> str:
    try:
        x = float(cell)
    except ValueError:
        return cell
    if x.is_integer() and abs(x) < 1e9:
        return str(int(x))
    return f"{x:.4g}"


def _summary(found: list[Verdict]) -> str:
    counts = {r: sum(v.result == r for v in found) for r in ("pass", "FAIL")}
    others = len(found) - counts["pass"] - counts["FAIL"]
    return (f"{counts['pass']} of {len(found)} claims pass, {counts['FAIL']} fail"
            + (f", {others} not checked" if others else ""))


def _header(total: float, quick: bool) -> tuple[str, str]:
    made = (f"Made by `symse3 reproduce{' --quick' if quick else ''}` on "
            f"{time.strftime('%Y-%m-%d %H:%M')} ({platform.machine()}, "
            f"{platform.python_implementation()} {platform.python_version()}), in {total:.0f} s.")
    note = ("Quick run: shorter simulations and fewer study cases than the paper's setting; "
            "criteria that need the full setting are not checked." if quick else "")
    return made, note


CITATION = ("C. Altafini, *Geometric Motion Control for a Kinematically Redundant Robotic Chain: "
            "Application to a Holonomic Mobile Manipulator*, J. Robotic Systems 20(5), 2003.")


def _markdown(sections: list[Section], out: Path, total: float, quick: bool) -> str:
    found = verdicts(sections, quick)
    made, note = _header(total, quick)
    cell = lambda text: str(text).replace("|", "\\|")  # noqa: E731
    lines = ["# Reproduction report", "", CITATION, "", made, ""] + ([note, ""] if note else [])
    lines += ["Contents: [verdict](#verdict) · " + " · ".join(
        f"[{s.short}](#{s.name})" for s in sections) + " · [detailed numbers](#numbers)", ""]
    lines += ['<a id="verdict"></a>', "", f"## Verdict: {_summary(found)}", "",
              "| | claim | paper | ours | criterion | verdict |", "|---|---|---|---|---|---|"]
    lines += [f"| {v.step.short} | {cell(v.claim.claim)} | {cell(v.claim.paper)} | "
              f"{cell(v.ours)} | {cell(v.criterion)} | **{v.result}** |" for v in found]
    lines.append("")
    for s in sections:
        lines += [f'<a id="{s.name}"></a>', "", f"## {s.title}", "", s.caption, "",
                  f"*Step `{s.name}`, {s.seconds:.1f} s. Files: "
                  + ", ".join(f"[{p.name}]({_rel(p, out)})" for p in s.files) + ".*", ""]
        lines += [f"![{img.stem}]({_rel(img, out)})\n" for img in s.images]
        for table in s.tables:
            header, body, n = _read_table(table)
            shown = f"first {len(body)} of {n} rows shown" if n > len(body) else f"{n} rows"
            lines += [f"Table [{table.name}]({_rel(table, out)}) ({shown}):", "",
                      "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
            lines += ["| " + " | ".join(r) + " |" for r in body]
            lines.append("")
    lines += ['<a id="numbers"></a>', "", "## Detailed numbers", ""]
    for s in (s for s in sections if s.numbers):
        lines += [f"### {s.title}", "", "| quantity | value |", "|---|---|"]
        lines += [f"| {cell(s.label(k)[0])} | {cell(_value(v, s.label(k)[1]))} |"
                  for k, v in s.numbers.items()]
        lines.append("")
    return "\n".join(lines) + "\n"


_STYLE = """
body{font-family:system-ui,sans-serif;max-width:1100px;margin:auto;padding:1em;line-height:1.4}
img{max-width:100%;height:auto}
.scroll{overflow-x:auto;max-width:100%;margin:0.5em 0 1em}
table{border-collapse:collapse;font-size:85%}
td,th{border:1px solid #ccc;padding:3px 6px;vertical-align:top;text-align:left}
td.num,td.step{text-align:right;white-space:nowrap}td.step{text-align:left}
.pass{color:#186a18;font-weight:bold}.FAIL{color:#b00;font-weight:bold}.other{color:#666}
nav ol{margin:0.2em 0}
figure{margin:1em 0}
"""


def _html(sections: list[Section], out: Path, total: float, quick: bool) -> str:
    e = html.escape
    found = verdicts(sections, quick)
    made, note = _header(total, quick)

    def md(text: str) -> str:  # the little Markdown our strings use: `code` and *emphasis*
        text = re.sub(r"`([^`]+)`", r"<code>\1</code>", e(text))
        return re.sub(r"\*([^*]+)\*", r"<i>\1</i>", text)

    def table(header, rows, num=(), first="") -> str:
        head = "".join(f"<th>{e(h)}</th>" for h in header)
        body = "".join("<tr>" + "".join(
            f"<td class='num'>{c}</td>" if i in num else
            f"<td class='{first}'>{c}</td>" if i == 0 and first else f"<td>{c}</td>"
            for i, c in enumerate(r)) + "</tr>" for r in rows)
        return f"<div class='scroll'><table><tr>{head}</tr>{body}</table></div>"

    parts = ["<!doctype html><html lang='en'><head><meta charset='utf-8'>",
             "<meta name='viewport' content='width=device-width, initial-scale=1'>",
             f"<title>symse3 reproduction report</title><style>{_STYLE}</style></head><body>",
             "<h1>Reproduction report</h1>", f"<p>{md(CITATION)}</p>", f"<p>{md(made)}</p>"]
    if note:
        parts.append(f"<p><b>{e(note)}</b></p>")
    parts.append("<nav><b>Contents</b><ol><li><a href='#verdict'>Verdict</a></li>"
                 "<li><a href='#figures'>Figures and studies</a><ol>"
                 + "".join(f"<li><a href='#{s.name}'>{e(s.title)}</a></li>" for s in sections)
                 + "</ol></li><li><a href='#numbers'>Detailed numbers</a></li></ol></nav>")
    parts.append(f"<h2 id='verdict'>Verdict: {e(_summary(found))}</h2>")
    parts.append("<p>One row per reproduced claim of the paper and per study result, computed "
                 "from the numbers measured in this run (detailed below).</p>")
    rows = [[e(v.step.short), e(v.claim.claim), e(v.claim.paper), e(v.ours), e(v.criterion),
             f"<span class='{v.result if v.result in ('pass', 'FAIL') else 'other'}'>"
             f"{e(v.result)}</span>"] for v in found]
    parts.append(table(["", "claim", "paper", "ours", "criterion", "verdict"], rows,
                       first="step"))
    parts.append("<h2 id='figures'>Figures and studies</h2>")
    for s in sections:
        links = ", ".join(f"<a href='{e(_rel(p, out))}'>{e(p.name)}</a>" for p in s.files)
        parts.append(f"<h3 id='{s.name}'>{e(s.title)}</h3><p>{e(s.caption)}</p>"
                     f"<p><i>Step <code>{e(s.name)}</code>, {s.seconds:.1f} s.</i> "
                     f"Files: {links}.</p>")
        for img in s.images:
            kind = "animation" if img.suffix == ".gif" else "figure"
            parts.append(f"<figure><img src='{e(_rel(img, out))}' alt='{e(img.stem)}'>"
                         f"<figcaption>{e(s.short)}: {kind} <code>{e(img.name)}</code>"
                         "</figcaption></figure>")
        for path in s.tables:
            header, body, n = _read_table(path)
            link = f"<a href='{e(_rel(path, out))}'>{e(path.name)}</a>"
            shown = (f"the first {len(body)} of its {n} rows (all of them in {link})"
                     if n > len(body) else f"{n} rows")
            parts.append(f"<p>Table {link}, {shown}:</p>")
            numeric = {i for i in range(len(header)) if body and all(
                re.fullmatch(r"-?[\d.e+-]+|nan|inf", r[i]) for r in body if i < len(r))}
            parts.append(table(header, [[e(c) for c in r] for r in body], numeric))
    parts.append("<h2 id='numbers'>Detailed numbers</h2>")
    for s in (s for s in sections if s.numbers):
        parts.append(f"<h3 id='numbers-{s.name}'>{e(s.title)}</h3>")
        rows = [[e(s.label(k)[0]), e(_value(v, s.label(k)[1]))] for k, v in s.numbers.items()]
        parts.append(table(["quantity", "value"], rows, num={1}))
    parts.append("</body></html>")
    return "\n".join(parts)


def _rel(path: Path, out: Path) -> str:
    return path.relative_to(out).as_posix()


def write(sections: list[Section], out: Path, total_seconds: float,
          quick: bool = False) -> list[Path]:
    """Write ``out/report.md`` and ``out/report.html``; return their paths.

    Parameters
    ----------
    sections : list of Section
        In report order.
    out : pathlib.Path
        The folder the steps wrote into (links are relative to it).
    total_seconds : float
        Wall time of the run (s).
    quick : bool
        Whether the run was ``--quick``.

    Returns
    -------
    list of pathlib.Path
        ``[report.md, report.html]``.
    """
    md, page = out / "report.md", out / "report.html"
    md.write_text(_markdown(sections, out, total_seconds, quick))
    page.write_text(_html(sections, out, total_seconds, quick))
    return [md, page]
