"""The documentation site and a reproduction report as a reader sees them: headless Chromium.

The site is built (``mkdocs build --strict``), a small real report is made next to it
(``symse3 reproduce --quick --only fig02 fig05 study_speed``: two figures and the speed table, about
15 s), and both are served on 127.0.0.1. Each page is loaded in a fresh headless Chromium whose
every request outside 127.0.0.1 is blocked and recorded. On each page:

* no request left 127.0.0.1 (MathJax and fonts ship with the site);
* no raw TeX (``\\(``, ``$$``) remains in the rendered text outside code, MathJax reported no
  TeX error, and the pages with formulas (and the table of contents) did typeset them;
* every image loaded, every local link (figures' PDFs, CSV tables) answers, every ``#anchor``
  exists, and the page does not scroll sideways (wide tables scroll inside their box);
* the browser console shows no error.

Chromium is Debian's ``chromium`` (``.ci/run`` installs it), driven by Playwright's Python package
(the ``test`` extra) with ``executable_path``; without either the test is skipped with the reason.
"""

from __future__ import annotations

import functools
import http.server
import os
import shutil
import subprocess
import sys
import threading
import urllib.error
import urllib.request
from pathlib import Path
from urllib.parse import urlparse

import pytest

ROOT = Path(__file__).resolve().parent.parent
CHROMIUM = next((p for p in map(shutil.which, ("chromium", "chromium-browser")) if p), None)
FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]
#: (page, has formulas): the conventions, the theory-to-code map, one API page, the report
PAGES = [("conventions/", True), ("theory-to-code/", True), ("api/se3/", False),
         ("reproduction/report.html", False)]
REPORT_STEPS = ["fig02", "fig05", "study_speed"]
#: every page of the site (use_directory_urls), for the layout test at 1280 px
ALL_PAGES = sorted("" if p.name == "index.md" else
                   p.relative_to(ROOT / "docs").with_suffix("").as_posix() + "/"
                   for p in (ROOT / "docs").rglob("*.md") if not p.name.startswith("_"))

pytestmark = [
    pytest.mark.skipif(CHROMIUM is None, reason="no Chromium found (Debian: apt-get install "
                       "chromium; .ci/run installs it)"),
]


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """The built site with a quick report in ``reproduction/``, served on 127.0.0.1."""
    pytest.importorskip("mkdocs")
    pytest.importorskip("playwright", reason="Playwright's Python package is in the test extra")
    site = tmp_path_factory.mktemp("site")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get(
        "PYTHONPATH", "")]), "NO_MKDOCS_2_WARNING": "1", "MPLBACKEND": "Agg"}
    build = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--quiet",
                            "--site-dir", str(site)], cwd=ROOT, env=env, capture_output=True,
                           text=True)
    assert build.returncode == 0, build.stderr[-4000:]
    report = subprocess.run([sys.executable, "-m", "symse3.cli", "reproduce", "--quick",
                             "--quiet", "--only", *REPORT_STEPS, "--out",
                             str(site / "reproduction")], cwd=site, env=env,
                            capture_output=True, text=True, timeout=600)
    assert report.returncode == 0, report.stderr[-4000:]
    handler = functools.partial(_QuietHandler, directory=str(site))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}/"
    httpd.shutdown()
    httpd.server_close()


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    """Headless Chromium with a fresh profile; requests outside 127.0.0.1 are blocked."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        context = p.chromium.launch_persistent_context(
            str(tmp_path_factory.mktemp("chromium-profile")), executable_path=CHROMIUM,
            headless=True, args=FLAGS, viewport={"width": 1280, "height": 900})
        context.outside = []

        def guard(route):
            if urlparse(route.request.url).hostname == "127.0.0.1":
                route.continue_()
            else:
                context.outside.append(route.request.url)
                route.abort()

        context.route("**/*", guard)
        yield context
        context.close()


_STATE = """async () => {
  if (window.MathJax && MathJax.startup && MathJax.startup.promise) {
    await MathJax.startup.promise;
  }
  const clone = document.body.cloneNode(true);
  clone.querySelectorAll("pre, code, script, style, mjx-assistive-mml").forEach(e => e.remove());
  return {
    text: clone.textContent,
    formulas: document.querySelectorAll("mjx-container").length,
    tocFormulas: document.querySelectorAll(".md-nav mjx-container").length,
    texErrors: [...document.querySelectorAll("mjx-merror")].map(e => e.textContent),
    brokenImages: [...document.images].filter(i => !i.complete || i.naturalWidth === 0)
      .map(i => i.src),
    images: document.images.length,
    links: [...new Set([...document.querySelectorAll("a[href]")].map(a => a.href.split("#")[0])
      .filter(h => h.startsWith(location.origin)))],
    missingAnchors: [...document.querySelectorAll("a[href^='#']")]
      .map(a => decodeURIComponent(a.getAttribute("href").slice(1)))
      .filter(id => id && !document.getElementById(id)),
    overflow: document.documentElement.scrollWidth - document.documentElement.clientWidth,
    wideTables: [...document.querySelectorAll(".md-content table")].filter(t => {
      const box = t.closest(".md-typeset__scrollwrap") || t.parentElement;
      return t.scrollWidth > t.clientWidth + 1 || box.scrollWidth > box.clientWidth + 1;
    }).map(t => t.textContent.trim().slice(0, 60)),
    wideCode: [...document.querySelectorAll(".md-content pre > code")]
      .filter(c => c.scrollWidth > c.clientWidth + 1).map(c => c.textContent.slice(0, 60)),
    smallImages: [...document.querySelectorAll(".md-content img")]
      .filter(i => i.getBoundingClientRect().width < 900 && !i.closest("a[href]"))
      .map(i => i.src),
  };
}"""


def _status(url: str) -> int:
    try:
        with urllib.request.urlopen(urllib.request.Request(url, method="HEAD")) as r:
            return r.status
    except urllib.error.HTTPError as err:
        return err.code


@pytest.mark.parametrize(("path", "has_math"), PAGES, ids=[p for p, _ in PAGES])
def test_page_renders_offline(server, browser, path, has_math):
    page = browser.new_page()
    errors = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("requestfailed", lambda r: errors.append(f"failed: {r.method} {r.url} {r.failure}"))
    try:
        response = page.goto(server + path, wait_until="load")
        assert response is not None and response.status == 200, path
        state = page.evaluate(_STATE)
    finally:
        page.close()
    outside, browser.outside[:] = list(browser.outside), []
    assert not outside, f"{path}: requests left 127.0.0.1: {outside[:5]}"
    assert not errors, f"{path}: console errors: {errors[:5]}"
    for raw in ("\\(", "\\)", "$$"):
        at = state["text"].find(raw)
        assert at < 0, f"{path}: raw TeX {raw!r} in the text: ...{state['text'][at - 80:at + 80]}"
    assert not state["texErrors"], f"{path}: MathJax errors {state['texErrors'][:5]}"
    if has_math:
        assert state["formulas"] > 10, f"{path}: MathJax typeset {state['formulas']} formulas"
    if path == "conventions/":  # headings with math: typeset in the table of contents too
        assert state["tocFormulas"] > 0
    if path.startswith("reproduction/"):
        assert state["images"] >= 3
    assert not state["brokenImages"], f"{path}: images that did not load {state['brokenImages']}"
    broken = [u for u in state["links"] if _status(u) != 200]
    assert not broken, f"{path}: links that do not answer {broken[:5]}"
    assert not state["missingAnchors"], f"{path}: anchors without a target " \
                                        f"{state['missingAnchors'][:5]}"
    assert state["overflow"] <= 0, f"{path}: the page scrolls sideways by {state['overflow']} px"
    _assert_fits(path, state)


@pytest.mark.parametrize("path", ALL_PAGES)
def test_every_page_fits_1280px(server, browser, path):
    """At 1280 px no table or code block is wider than its column, and every figure is shown
    at 900 px or more or opens full size on a click."""
    page = browser.new_page()
    try:
        assert page.goto(server + path, wait_until="load").status == 200, path
        state = page.evaluate(_STATE)
    finally:
        page.close()
    _assert_fits(path, state)


def _assert_fits(path, state):
    assert not state["wideTables"], f"{path}: tables wider than the column {state['wideTables']}"
    assert not state["wideCode"], f"{path}: code blocks wider than the column " \
                                  f"{state['wideCode']}"
    assert not state["smallImages"], f"{path}: images under 900 px that do not open full " \
                                     f"size {state['smallImages']}"
