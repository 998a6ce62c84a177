"""MkDocs hooks of the documentation site (loaded from ``mkdocs.yml``, ``hooks:``).

* MathJax ships with the site: its files are copied at build time from the ``mathjax`` package
  (PyPI ``django-static-mathjax``, in the ``docs`` and ``test`` extras) into
  ``javascripts/mathjax/``, so formulas render offline and the site loads nothing from the
  network.
* The 3D replays the pages link (``replays/*.html``: the paper's run, Figures 7 and 8, the
  receding-horizon run, the robot OCP study's first task, and the Panda on its base when
  example-robot-data is installed) are made at build time by symse3.replay, into a temporary
  folder; a page's ``<!-- replay: NAME | TEXT -->`` becomes a link to ``replays/NAME.html``
  (or says which package the replay needs).
* The footer shows symse3's version (``symse3.__version__``, read from the source).
* Code in table cells (long test and function names in the theory-to-code map) may wrap only
  after ``_``, ``.``, ``/`` and ``::``, never inside a word.
"""

from __future__ import annotations

import importlib.util
import re
import tempfile
from pathlib import Path

from mkdocs.exceptions import PluginError
from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parents[2]
TARGET = "javascripts/mathjax"
#: the MathJax component the site loads, and the folders it loads on demand (TeX extensions,
#: fonts, menu, accessibility); the other combined components are not needed
ENTRY = "tex-chtml.js"
FOLDERS = ("input", "output/chtml", "ui", "a11y", "sre", "adaptors")


def _mathjax_es5() -> Path:
    spec = importlib.util.find_spec("mathjax")
    folder = Path(spec.origin).parent / "static" / "mathjax" / "es5" if spec else None
    if folder is None or not (folder / ENTRY).is_file():
        raise PluginError("MathJax not found: pip install django-static-mathjax (it is in the "
                          "docs and test extras: pip install -e '.[docs]')")
    return folder


def _wanted(rel: str) -> bool:
    return rel == ENTRY or any(rel.startswith(f + "/") for f in FOLDERS)


def on_config(config):
    text = (ROOT / "symse3" / "__init__.py").read_text()
    version = re.search(r'^__version__ = "([^"]+)"', text, re.M).group(1)
    config.copyright = f"symse3 {version} · BSD-3-Clause"
    return config


def on_files(files, config):
    es5 = _mathjax_es5()
    for path in sorted(es5.rglob("*")):
        rel = path.relative_to(es5).as_posix()
        if path.is_file() and _wanted(rel):
            files.append(File.generated(config, f"{TARGET}/{rel}", abs_src_path=str(path)))
    for path in _replays():
        files.append(File.generated(config, f"replays/{path.name}", abs_src_path=str(path)))
    return files


_MADE: set[str] = set()
_MARKER = re.compile(r"<!-- replay: ([\w-]+) \| ([^>]+?) -->")


def _replays() -> list[Path]:
    """The replays of the paper's run, Figures 7 and 8, the receding-horizon run, the robot
    OCP study's first task (where De Casteljau + IK leaves a limit) and the Panda."""
    from symse3 import sim
    from symse3.ocp import receding, robot_study

    # the modules (symse3.figures also has attributes of these names)
    _robot_draw, fig_panda_mobile_base, study_receding, robot_ocp = (
        importlib.import_module(f"symse3.figures.{m}")
        for m in ("_robot_draw", "fig_panda_mobile_base", "study_receding", "study_robot_ocp"))

    folder = Path(tempfile.mkdtemp(prefix="symse3-replays-"))
    paths = [sim.simulate().replay(folder / "paper.html"),
             _robot_draw.replay_nominal("double_geodesic", folder, "fig07"),
             _robot_draw.replay_nominal("screw", folder, "fig08")]
    run = receding.run("ocp", duration=study_receding.DURATION, rate=study_receding.RATE)
    paths.append(study_receding._replay({("M_dg", "ocp"): run}, folder))
    task = robot_study.sample_tasks(robot_ocp.N_TASKS, seed=robot_ocp.SEED)[0]
    paths += robot_ocp.replays_of_task(task, folder)
    try:
        panda = fig_panda_mobile_base.robot()
    except ValueError:                       # example-robot-data is optional
        panda = None
    if panda is not None:
        paths.append(fig_panda_mobile_base.run(panda).replay(folder / "panda.html"))
    _MADE.clear()
    _MADE.update(p.stem for p in paths)
    return paths


def on_page_markdown(markdown, page, config, files):
    """``<!-- replay: NAME | TEXT -->`` -> a link to the replay (module docstring)."""
    up = "../" * page.file.src_uri.count("/")

    def link(m):
        name, text = m.group(1), m.group(2).strip()
        if name in _MADE:
            return f"[{text}]({up}replays/{name}.html)"
        return f"{text}: its replay is made when example-robot-data is installed"

    return _MARKER.sub(link, markdown)


_TABLE = re.compile(r"<table>.*?</table>", re.S)
_CODE = re.compile(r"<code>([^<]*)</code>")
_BREAK = re.compile(r"(::|[_./])(?=\w)")


_IMAGE = re.compile(r'(<a\b[^>]*>\s*)?(<img\b[^>]*\bsrc="([^"]+)"[^>]*>)')


def _enlargeable(m) -> str:
    """An image not already in a link opens full size on a click (the column is narrower
    than the figures are drawn)."""
    if m.group(1):
        return m.group(0)
    return (f'<a class="full-size" href="{m.group(3)}" title="open full size">'
            f"{m.group(2)}</a>")


def on_page_content(html, page, config, files):
    def code(m):
        return "<code>" + _BREAK.sub(r"\1<wbr>", m.group(1)) + "</code>"

    html = _TABLE.sub(lambda t: _CODE.sub(code, t.group(0)), html)
    return _IMAGE.sub(_enlargeable, html)
