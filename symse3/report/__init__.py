"""The reproduction report of ``symse3 reproduce``: a verdict, the figures, the numbers.

Each step of :mod:`symse3.figures` (a module ``figNN_*`` or ``study_*``) writes its files (PNG and
PDF figures, a GIF, CSV tables, and a JSON file of the numbers it measured) and declares, next
to its code,

* ``CAPTION``: what the paper shows and what ours shows;
* ``FIGURES``: ``{image file name: caption}``, what each figure it writes shows and what to
  look for;
* ``NUMBERS``: ``{key: (label, unit)}``, how each measured number is shown (the key without the
  step's prefix, as in the JSON);
* ``CLAIMS``: a list of :class:`Claim`, the paper's statements (and the study's results) that
  the step reproduces, each with the measured number that tests it and the criterion. A claim's
  ``kind`` puts it in one of three lists: the paper's claims and study results (the verdict),
  the speed targets (which depend on the machine and its load, with the run's conditions beside
  them), and consistency checks (true by construction: a failure there is a bug, not a failed
  reproduction).

The report (``report.md`` and ``report.html`` from the same data, :mod:`symse3.report._pages`)
opens with the run's conditions and the verdict table, one row per claim, computed from the
numbers just measured, and the steps that failed or were skipped with their reason; then every
figure with its caption and its files; then every number, grouped per step, with its label and
unit. Adding a figure means adding a module with these declarations; nothing here changes.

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

import importlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from symse3.report import _pages as _report_pages
from symse3.report._pages import KINDS, MAX_ROWS, value_text
from symse3.report.conditions import RunConditions

__all__ = ["Claim", "Section", "section_for", "not_run", "verdicts", "failed", "write", "KINDS",
           "MAX_ROWS", "RunConditions"]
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
    (shorter runs, fewer cases) reports it as not checked. ``kind`` is ``"paper"`` (a claim of
    the paper or a study result), ``"speed"`` (a speed target: it depends on the machine and its
    load) or ``"consistency"`` (true by construction). ``also`` names numbers shown beside the
    value (a median beside a worst case, say).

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
    kind : str
        ``"paper"``, ``"speed"`` or ``"consistency"``.
    also : tuple of str
        Full keys of numbers shown beside the value.

    Raises
    ------
    ValueError
        Neither at_most nor at_least given, or an unknown kind.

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
    kind: str = "paper"
    also: tuple[str, ...] = ()

    def __post_init__(self):
        if self.at_most is None and self.at_least is None:
            raise ValueError(f"claim {self.claim!r}: give at_most, at_least or both")
        if self.kind not in KINDS:
            raise ValueError(f"claim {self.claim!r}: kind must be one of {', '.join(KINDS)}, "
                             f"not {self.kind!r}")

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
    captions : dict of str to str
        ``FIGURES``: the caption of each image, by file name.
    status : str
        ``"done"``, ``"failed"`` or ``"skipped"``.
    reason : str
        Why a step failed or was skipped (one line).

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
    captions: dict = field(default_factory=dict)
    status: str = "done"
    reason: str = ""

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
    ``CAPTION``, ``FIGURES``, ``NUMBERS`` and ``CLAIMS``.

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
    ValueError
        The step wrote an image that ``FIGURES`` gives no caption for.

    Examples
    --------
    >>> section = section_for("fig02_aligned", [], 0.0)   # the files the step wrote: none yet
    >>> section.short, len(section.claims), [v.result for v in verdicts([section])]
    ('Figure 2', 3, ['not run', 'not run', 'not run'])
    """
    section = _declared(name, seconds)
    for p in paths:
        if p.suffix == ".json":
            section.numbers.update(json.loads(p.read_text()))
    section.images = [p for p in paths if p.suffix in (".png", ".gif")]
    section.tables = [p for p in paths if p.suffix == ".csv"]
    section.files = sorted(paths, key=lambda p: (p.suffix, p.name))
    missing = [p.name for p in section.images if p.name not in section.captions]
    if missing:
        raise ValueError(f"step {name} wrote {', '.join(missing)} without a caption in its "
                         "FIGURES")
    return section


def not_run(name: str, status: str, reason: str, seconds: float = 0.0) -> Section:
    """The section of a step that failed or was skipped: its declarations, no numbers.

    Its claims show in the verdict as not reproduced (``"FAIL (step failed)"`` or
    ``"skipped"``), and the step with its one-line ``reason`` in the list of steps that did
    not run.

    Parameters
    ----------
    name : str
        A step of :func:`symse3.figures.steps`.
    status : str
        ``"failed"`` or ``"skipped"``.
    reason : str
        One line: the error, or what the step needs and the command that installs it.
    seconds : float
        How long it ran before it failed (s).

    Returns
    -------
    Section

    Examples
    --------
    >>> s = not_run("fig02_aligned", "failed", "ValueError: demo")
    >>> {v.result for v in verdicts([s])}
    {'FAIL (step failed)'}
    """
    if status not in ("failed", "skipped"):
        raise ValueError(f"not_run: status must be 'failed' or 'skipped', not {status!r}")
    try:
        section = _declared(name, seconds)
    except ImportError as err:  # a step that cannot even be imported still gets its row
        section = Section(name, name, "", seconds)
        reason = reason or f"{type(err).__name__}: {err}"
    section.status, section.reason = status, reason
    return section


def _declared(name: str, seconds: float) -> Section:
    """A step's section from its module's declarations, before it has written anything."""
    module = importlib.import_module(f"symse3.figures.{name}")
    return Section(
        name=name,
        title=(module.__doc__ or name).strip().splitlines()[0],
        caption=" ".join(getattr(module, "CAPTION", "").split()),
        seconds=seconds,
        labels=dict(getattr(module, "NUMBERS", {})),
        claims=list(getattr(module, "CLAIMS", [])),
        captions={k: " ".join(v.split()) for k, v in getattr(module, "FIGURES", {}).items()},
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
        ``"pass"``, ``"FAIL"``, ``"not run"`` (a number it needs was not measured),
        ``"not checked (quick run)"``, ``"FAIL (step failed)"`` or ``"skipped"``.
    """

    step: Section
    claim: Claim
    ours: str
    criterion: str
    result: str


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
            value, ok = c.check(numbers)
            ours, criterion = _described(c, value, numbers, owner)
            if s.status == "failed":
                result = "FAIL (step failed)"
            elif s.status == "skipped":
                result = "skipped"
            elif ok is None:
                result = "not run"
            elif quick and not c.quick:
                result = "not checked (quick run)"
            else:
                result = "pass" if ok else "FAIL"
            out.append(Verdict(s, c, ours, criterion, result))
    return out


def _described(c: Claim, value, numbers: dict, owner: dict) -> tuple[str, str]:
    """The verdict's "ours" (the value, with the numbers of ``also``) and criterion columns."""
    def label(key):
        return owner[key].label(key) if key in owner else (key, "")

    name, unit = label(c.key)
    bounds = [f"≥ {c.at_least:.6g}" if c.at_least is not None else "",
              f"≤ {c.at_most:.6g}" if c.at_most is not None else ""]
    bound = " and ".join(b for b in bounds if b)
    if c.per is None:
        ours, criterion = value_text(value, unit), f"{name} {bound} {unit}".strip()
    else:
        per_name, per_unit = label(c.per)
        if per_name == name:  # the same quantity of two steps
            name, per_name = (f"{name} ({owner[k].short})" if k in owner else name
                              for k in (c.key, c.per))
        ours = (f"{value_text(value)} = {value_text(numbers.get(c.key), unit)} / "
                f"{value_text(numbers.get(c.per), per_unit)}" if value is not None else "")
        criterion = f"ratio {bound}: {name} / {per_name}"
    beside = [f"{label(k)[0]}: {value_text(numbers[k], label(k)[1])}" for k in c.also
              if k in numbers]
    if beside and value is not None:
        ours += " (" + "; ".join(beside) + ")"
    return ours, criterion


def write(sections: list[Section], out: Path, total_seconds: float, quick: bool = False,
          conditions: RunConditions | None = None) -> list[Path]:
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
    conditions : RunConditions, optional
        The run's conditions (:meth:`RunConditions.now` at its start, :meth:`ended` at its
        end); default: taken now.

    Returns
    -------
    list of pathlib.Path
        ``[report.md, report.html]``.
    """
    run = _report_pages.Run(sections, verdicts(sections, quick), out, total_seconds, quick,
                            conditions or RunConditions.now())
    md, page = out / "report.md", out / "report.html"
    md.write_text(_report_pages.markdown(run))
    page.write_text(_report_pages.html_page(run))
    return [md, page]


def failed(sections: list[Section], quick: bool = False) -> bool:
    """Whether a run did not reproduce: a step failed, or a claim of the paper or a consistency
    check failed (speed targets, which depend on the machine's load, do not count).

    Examples
    --------
    >>> failed([not_run("fig02_aligned", "skipped", "needs X")])
    False
    >>> failed([not_run("fig02_aligned", "failed", "ValueError: demo")])
    True
    """
    return (any(s.status == "failed" for s in sections)
            or any(v.result == "FAIL" and v.claim.kind != "speed"
                   for v in verdicts(sections, quick)))
