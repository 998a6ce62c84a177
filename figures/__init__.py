"""Figure and study scripts that reproduce the paper's Figures 2-10 and the comparison studies.

Each module here whose name starts with ``fig`` or ``study`` defines

    make(out: pathlib.Path, quick: bool = False) -> list[pathlib.Path]

which writes its files (PNG and PDF for figures, CSV for tables, a JSON file of the numbers it
measured) into ``out`` and returns their paths, and declares what the report shows of it
(:mod:`symse3.report`): ``CAPTION`` (what the paper shows, what ours shows), ``FIGURES``
(``{image file name: caption}``: what each figure it writes shows and what to look for),
``NUMBERS`` (``{key: (label, unit)}`` of its JSON numbers) and ``CLAIMS`` (a list of
:class:`symse3.report.Claim`: the paper's statements it reproduces, each with the measured
number that tests it and the criterion; these are the rows of the report's verdict table).
``python -m symse3.figures`` and ``symse3 reproduce`` run them all: two at a time on worker
processes, except the modules that set ``ALONE`` (a string: why), which run one after the other
with the machine to themselves once the others are done (those that time themselves, such as
the speed study, and those that already use every core). A module
that needs an optional package names its distribution in ``NEEDS`` (e.g. "example-robot-data"):
without it, :func:`run` raises :class:`StepSkipped` and ``symse3 reproduce`` goes on without
that step, saying why in the report's verdict. The package is the repository's top-level
folder ``figures/``, installed as ``symse3.figures``.
"""

from __future__ import annotations

import contextlib
import importlib
import io
import pkgutil
from importlib import metadata
from pathlib import Path

#: the extra of pyproject.toml that installs each optional package a step may need
EXTRAS = {"example-robot-data": "robots"}


class StepSkipped(Exception):
    """A step that cannot run here (an optional package is missing); the message says why."""


def runs_alone(name: str) -> bool:
    """Whether step ``name`` must have the machine to itself (its module sets ``ALONE``).

    >>> runs_alone("study_speed"), runs_alone("fig02_aligned")
    (True, False)
    """
    return bool(getattr(importlib.import_module(f"{__name__}.{name}"), "ALONE", ""))


def steps() -> list[str]:
    """Names of the figure and study modules, in the order they are run.

    >>> steps()[:2], "study_friction" in steps()
    (['fig02_aligned', 'fig03_generic'], True)
    """
    names = [m.name for m in pkgutil.iter_modules(__path__)]
    return sorted(n for n in names if n.startswith(("fig", "study")))


@contextlib.contextmanager
def _silenced():
    """No tqdm progress bars (whatever ``disable=`` a step passes) and no prints on stdout."""
    from tqdm import tqdm

    original = tqdm.__init__

    def quiet_init(self, *args, **kwargs):
        kwargs["disable"] = True
        original(self, *args, **kwargs)

    tqdm.__init__ = quiet_init
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            yield
    finally:
        tqdm.__init__ = original


def run(name: str, out: Path, quick: bool = False, quiet: bool = False) -> list[Path]:
    """Run one figure or study module and return the files it wrote (StepSkipped if it needs
    a package that is not installed): what ``symse3 reproduce --only NAME`` does for one step,
    without the report.

    Parameters
    ----------
    name : str
        A step of :func:`steps`, e.g. ``"fig06_initial"`` (the paper's Figure 6) or
        ``"study_friction"``.
    out : pathlib.Path
        The folder to write into (created if needed).
    quick : bool
        Shorter runs and smaller studies (a smoke test).
    quiet : bool
        Silence the step's progress bars and printed output (``symse3 reproduce --quiet``);
        warnings and errors still reach stderr.

    Returns
    -------
    list of pathlib.Path
        The files written: PNG and PDF for each figure, CSV tables, one JSON file of the
        numbers the step measured (its keys are the report's numbers).

    Raises
    ------
    StepSkipped
        The step needs an optional package that is not installed (the message says how to
        install it).
    ModuleNotFoundError
        ``name`` is not a step.

    Examples
    --------
    >>> import json, tempfile
    >>> from pathlib import Path
    >>> out = Path(tempfile.mkdtemp())
    >>> files = run("fig06_initial", out, quiet=True)
    >>> sorted(p.suffix for p in files)
    ['.json', '.pdf', '.png']
    >>> numbers = json.loads((out / "fig06_initial.json").read_text())
    >>> 1.0 < numbers["fig06_initial_condition"] < 2.0
    True
    """
    module = importlib.import_module(f"{__name__}.{name}")
    needs = getattr(module, "NEEDS", None)
    if needs is not None:
        try:
            metadata.distribution(needs)
        except metadata.PackageNotFoundError:
            extra = EXTRAS.get(needs)
            how = (f"from a clone: python3 -m pip install -e '.[{extra}]'" if extra else
                   f"python3 -m pip install {needs}")
            raise StepSkipped(f"needs the optional package {needs}, which is not installed; "
                              f"{how}") from None
    out.mkdir(parents=True, exist_ok=True)
    with _silenced() if quiet else contextlib.nullcontext():
        return list(module.make(out, quick=quick))
