"""The two pages of the reproduction report, ``report.md`` and ``report.html``, from one run.

Both show the same things in the same order: the run's conditions; the verdict (the paper's
claims and the studies' results, the steps that failed or were skipped with their reason, the
speed targets with the conditions they were measured in, the consistency checks); every figure
with its caption; every number. :mod:`symse3.report` collects the data (its sections and
verdicts are what a page reads) and imports this module, never the other way round.
"""

from __future__ import annotations

import csv
import html
import re
from dataclasses import dataclass
from pathlib import Path

from symse3.report.conditions import RunConditions

__all__ = ["Run", "markdown", "html_page", "value_text", "KINDS", "MAX_ROWS", "CITATION"]

#: the three lists of claims, in report order: (kind, heading)
KINDS = {"paper": "the paper's claims and the studies' results",
         "speed": "speed targets (this machine, this run)",
         "consistency": "consistency checks (true by construction: a failure is a bug)"}

#: rows of a CSV table shown in the report (the rest is in the linked file)
MAX_ROWS = 30
CITATION = ("C. Altafini, *Geometric Motion Control for a Kinematically Redundant Robotic Chain: "
            "Application to a Holonomic Mobile Manipulator*, J. Robotic Systems 20(5), 2003.")
SPEED_NOTE = ("Timings depend on the machine and on what else it runs. A ratio is the "
              "reference's time over ours (above 1: ours is faster), as its criterion names it; "
              "milliseconds are wall time inside the loop.")


def value_text(x, unit: str = "") -> str:
    """A measured number (or list, or text) with its unit; ``"not reached"`` for None.

    Examples
    --------
    >>> value_text(2e-12, "m"), value_text([1.0, 2.5]), value_text(None)
    ('2e-12 m', '1, 2.5', 'not reached')
    """
    if x is None:
        return "not reached"
    if isinstance(x, bool) or not isinstance(x, int | float):
        text = ", ".join(f"{v:g}" for v in x) if isinstance(x, list) else str(x)
    else:
        text = f"{x:.3g}" if isinstance(x, float) else str(x)
    return f"{text} {unit}".strip()


@dataclass(frozen=True)
class Run:
    """Everything a page shows: the sections, their verdicts, the folder, the run."""

    sections: list  # of report.Section
    verdicts: list  # of report.Verdict
    out: Path
    seconds: float
    quick: bool
    conditions: RunConditions

    def of_kind(self, kind: str) -> list:
        """The verdicts of one list (``report.KINDS``)."""
        return [v for v in self.verdicts if v.claim.kind == kind]

    @property
    def not_run(self) -> list:
        """The steps that failed or were skipped."""
        return [s for s in self.sections if s.status != "done"]

    @property
    def done(self) -> list:
        """The steps that ran."""
        return [s for s in self.sections if s.status == "done"]


def _summary(found: list, noun: str = "claims") -> str:
    counts = {r: sum(v.result == r for v in found) for r in ("pass", "FAIL")}
    failed_steps = sum(v.result == "FAIL (step failed)" for v in found)
    others = len(found) - counts["pass"] - counts["FAIL"] - failed_steps
    of = f"{len(found)} {noun}".strip()
    text = f"{counts['pass']} of {of} pass, {counts['FAIL'] + failed_steps} fail"
    if failed_steps:
        text += f" ({failed_steps} because their step failed)"
    return text + (f", {others} not checked" if others else "")


def _headline(run: Run) -> str:
    text = _summary(run.of_kind("paper"))
    for kind, noun in (("speed", "speed targets"), ("consistency", "consistency checks")):
        found = run.of_kind(kind)
        if found:
            text += f"; {noun}: {_summary(found, noun='')}"
    failed = [s for s in run.not_run if s.status == "failed"]
    skipped = [s for s in run.not_run if s.status == "skipped"]
    if failed:
        text += f"; {len(failed)} step{'s' if len(failed) > 1 else ''} failed"
    if skipped:
        text += f"; {len(skipped)} step{'s' if len(skipped) > 1 else ''} skipped"
    return text


def _header_lines(run: Run) -> list[str]:
    c = run.conditions
    lines = [f"Made by `symse3 reproduce{' --quick' if run.quick else ''}` on {c.date} in "
             f"{run.seconds:.0f} s, commit {c.commit}.",
             f"Machine: {c.machine()}.", f"Packages: {c.packages()}."]
    if run.quick:
        lines.append("Quick run: shorter simulations and fewer study cases than the paper's "
                     "setting; criteria that need the full setting are not checked.")
    return lines


def _speed_note(run: Run) -> str:
    return f"{SPEED_NOTE} Measured on: {run.conditions.machine()}."


def _not_run_row(s) -> list[str]:
    return [s.name, "FAILED" if s.status == "failed" else "skipped", s.reason]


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


def _rel(path: Path, out: Path) -> str:
    return path.relative_to(out).as_posix()


def markdown(run: Run) -> str:
    """``report.md``."""
    cell = lambda text: str(text).replace("|", "\\|")  # noqa: E731
    lines = ["# Reproduction report", "", CITATION, ""]
    for line in _header_lines(run):
        lines += [line, ""]
    lines += ["Contents: [verdict](#verdict) · " + " · ".join(
        f"[{s.short}](#{s.name})" for s in run.done) + " · [detailed numbers](#numbers)", ""]
    lines += ['<a id="verdict"></a>', "", f"## Verdict: {_headline(run)}", ""]
    if run.not_run:
        lines += ["Steps that did not run:", "", "| step | status | why |", "|---|---|---|"]
        lines += ["| " + " | ".join(cell(c) for c in _not_run_row(s)) + " |" for s in run.not_run]
        lines.append("")
    for kind, heading in KINDS.items():
        found = run.of_kind(kind)
        if not found:
            continue
        lines += [f"### {heading[0].upper() + heading[1:]}: {_summary(found)}", ""]
        if kind == "speed":
            lines += [_speed_note(run), ""]
        lines += ["| | claim | paper | ours | criterion | verdict |", "|---|---|---|---|---|---|"]
        lines += [f"| {v.step.short} | {cell(v.claim.claim)} | {cell(v.claim.paper)} | "
                  f"{cell(v.ours)} | {cell(v.criterion)} | **{v.result}** |" for v in found]
        lines.append("")
    for s in run.done:
        lines += [f'<a id="{s.name}"></a>', "", f"## {s.title}", "", s.caption, "",
                  f"*Step `{s.name}`, {s.seconds:.1f} s. Files: "
                  + ", ".join(f"[{p.name}]({_rel(p, run.out)})" for p in s.files) + ".*", ""]
        for img in s.images:
            lines += [f"![{img.stem}]({_rel(img, run.out)})", "",
                      f"*{s.short}, `{img.name}`: {s.captions[img.name]}*", ""]
        for table in s.tables:
            header, body, n = _read_table(table)
            shown = f"first {len(body)} of {n} rows shown" if n > len(body) else f"{n} rows"
            lines += [f"Table [{table.name}]({_rel(table, run.out)}) ({shown}):", "",
                      "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
            lines += ["| " + " | ".join(r) + " |" for r in body]
            lines.append("")
    lines += ['<a id="numbers"></a>', "", "## Detailed numbers", ""]
    for s in (s for s in run.done if s.numbers):
        lines += [f"### {s.title}", "", "| quantity | value |", "|---|---|"]
        lines += [f"| {cell(s.label(k)[0])} | {cell(value_text(v, s.label(k)[1]))} |"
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
figure{margin:1em 0}figcaption{font-size:90%;color:#333}
.conditions{font-size:90%;color:#333}
"""


def _md(text: str) -> str:
    """The little Markdown our strings use: `code` and *emphasis*."""
    text = re.sub(r"`([^`]+)`", r"<code>\1</code>", html.escape(text))
    return re.sub(r"\*([^*]+)\*", r"<i>\1</i>", text)


def _table(header, rows, num=(), first="") -> str:
    e = html.escape
    head = "".join(f"<th>{e(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(
        f"<td class='num'>{c}</td>" if i in num else
        f"<td class='{first}'>{c}</td>" if i == 0 and first else f"<td>{c}</td>"
        for i, c in enumerate(r)) + "</tr>" for r in rows)
    return f"<div class='scroll'><table><tr>{head}</tr>{body}</table></div>"


def _result(result: str) -> str:
    css = "pass" if result == "pass" else "FAIL" if result.startswith("FAIL") else "other"
    return f"<span class='{css}'>{html.escape(result)}</span>"


def _verdict_html(run: Run) -> list[str]:
    e = html.escape
    parts = [f"<h2 id='verdict'>Verdict: {e(_headline(run))}</h2>",
             "<p>One row per claim, computed from the numbers measured in this run (detailed "
             "below).</p>"]
    if run.not_run:
        parts.append("<p><b>Steps that did not run</b> (their claims are not reproduced):</p>")
        rows = [[f"<code>{e(s.name)}</code>", _result(status), _md(why)]
                for s in run.not_run for _, status, why in [_not_run_row(s)]]
        parts.append(_table(["step", "status", "why"], rows))
    for kind, heading in KINDS.items():
        found = run.of_kind(kind)
        if not found:
            continue
        parts.append(f"<h3 id='verdict-{kind}'>{e(heading[0].upper() + heading[1:])}: "
                     f"{e(_summary(found))}</h3>")
        if kind == "speed":
            parts.append(f"<p>{e(_speed_note(run))}</p>")
        rows = [[e(v.step.short), e(v.claim.claim), e(v.claim.paper), e(v.ours),
                 e(v.criterion), _result(v.result)] for v in found]
        parts.append(_table(["", "claim", "paper", "ours", "criterion", "verdict"], rows,
                            first="step"))
    return parts


def _section_html(s, out: Path) -> list[str]:
    e = html.escape
    links = ", ".join(f"<a href='{e(_rel(p, out))}'>{e(p.name)}</a>" for p in s.files)
    parts = [f"<h3 id='{s.name}'>{e(s.title)}</h3><p>{e(s.caption)}</p>"
             f"<p><i>Step <code>{e(s.name)}</code>, {s.seconds:.1f} s.</i> Files: {links}.</p>"]
    for img in s.images:
        src = e(_rel(img, out))
        parts.append(f"<figure><a href='{src}'><img src='{src}' alt='{e(s.short)}: "
                     f"{e(img.stem)}'></a><figcaption><b>{e(s.short)}</b> "
                     f"(<code>{e(img.name)}</code>): {e(s.captions[img.name])}</figcaption>"
                     "</figure>")
    for path in s.tables:
        header, body, n = _read_table(path)
        link = f"<a href='{e(_rel(path, out))}'>{e(path.name)}</a>"
        shown = (f"the first {len(body)} of its {n} rows (all of them in {link})"
                 if n > len(body) else f"{n} rows")
        parts.append(f"<p>Table {link}, {shown}:</p>")
        numeric = {i for i in range(len(header)) if body and all(
            re.fullmatch(r"-?[\d.e+-]+|nan|inf", r[i]) for r in body if i < len(r))}
        parts.append(_table(header, [[e(c) for c in r] for r in body], numeric))
    return parts


def html_page(run: Run) -> str:
    """``report.html``: the same content as :func:`markdown`, with the figures inline."""
    e = html.escape
    parts = ["<!doctype html><html lang='en'><head><meta charset='utf-8'>",
             "<meta name='viewport' content='width=device-width, initial-scale=1'>",
             f"<title>symse3 reproduction report</title><style>{_STYLE}</style></head><body>",
             "<h1>Reproduction report</h1>", f"<p>{_md(CITATION)}</p>"]
    lines = _header_lines(run)
    parts.append("<p class='conditions'>" + "<br>".join(_md(x) for x in lines[:3]) + "</p>")
    parts += [f"<p><b>{e(x)}</b></p>" for x in lines[3:]]
    parts.append("<nav><b>Contents</b><ol><li><a href='#verdict'>Verdict</a></li>"
                 "<li><a href='#figures'>Figures and studies</a><ol>"
                 + "".join(f"<li><a href='#{s.name}'>{e(s.title)}</a></li>" for s in run.done)
                 + "</ol></li><li><a href='#numbers'>Detailed numbers</a></li></ol></nav>")
    parts += _verdict_html(run)
    parts.append("<h2 id='figures'>Figures and studies</h2>")
    for s in run.done:
        parts += _section_html(s, run.out)
    parts.append("<h2 id='numbers'>Detailed numbers</h2>")
    for s in (s for s in run.done if s.numbers):
        parts.append(f"<h3 id='numbers-{s.name}'>{e(s.title)}</h3>")
        rows = [[e(s.label(k)[0]), e(value_text(v, s.label(k)[1]))] for k, v in s.numbers.items()]
        parts.append(_table(["quantity", "value"], rows, num={1}))
    parts.append("</body></html>")
    return "\n".join(parts)
