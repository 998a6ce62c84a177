"""The reproduction report (a verdict first, the figures, the numbers) and the speed step."""

import csv
import json
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

from symse3 import cli, figures, report
from symse3.figures import study_speed


def test_speed_step_measures_ratios_and_the_report_carries_them(tmp_path):
    paths = study_speed.make(tmp_path, quick=True)
    numbers = json.loads((tmp_path / "study_speed.json").read_text())
    assert {"speedup_SE3_exp", "speedup_SE3_log", "speedup_forward_dynamics",
            "simulation_real_time_factor"} <= set(numbers)
    assert all(v > 0 for v in numbers.values())
    with (tmp_path / "study_speed.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    # the calls bench/bench_se3.py and bench/bench_dynamics.py time
    assert [r["Pinocchio call"] for r in rows] == ["pin.exp6(nu)", "pin.log6(g)", "pin.aba"]

    section = report.section_for("study_speed", paths, seconds=1.5)
    assert section.images and section.tables and section.numbers == numbers
    md, page = report.write([section], tmp_path, total_seconds=2.0, quick=True)
    text, html = md.read_text(), page.read_text()
    # the numbers with their labels and units, not raw keys
    assert "| pin.exp6 from Python / generated C |" in text
    assert "speedup_SE3_exp" not in text
    # a quick run's timings are not judged against the full-run targets
    assert text.count("**not checked (quick run)**") == len(study_speed.CLAIMS)
    assert "![study_speed](study_speed.png)" in text and "in 2 s" in text
    # the speed targets in their own list, with the ratio's direction; a real caption
    assert "### Speed targets (this machine, this run)" in text
    assert "above 1: ours is faster" in text
    assert study_speed.FIGURES["study_speed.png"][:40] in " ".join(html.split())
    assert "<img src='study_speed.png'" in html and "href='study_speed.pdf'" in html


def _section(tmp_path, rows: int) -> report.Section:
    table = tmp_path / "study_demo.csv"
    with table.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["run", "error_mm"])
        w.writerows([i, 0.5 * i] for i in range(rows))
    claims = [report.Claim("small error", "Section 9", key="study_demo: error_mm", at_most=1.0),
              report.Claim("halved", "ours", key="study_demo: a", per="study_demo: b",
                           at_most=0.5),
              report.Claim("needs the full run", "ours", key="study_demo: a", at_least=10.0,
                           quick=False),
              report.Claim("not measured", "ours", key="study_demo: missing", at_least=0.0)]
    numbers = {"study_demo: error_mm": 2.5, "study_demo: a": 1.0, "study_demo: b": 4.0}
    return report.Section("study_demo", "Study: a demo", "What it shows.", 0.1,
                          tables=[table], files=[table], numbers=numbers,
                          labels={"a": ("part", "s"), "b": ("whole", "s")}, claims=claims)


def test_verdict_rows_are_computed_from_the_numbers(tmp_path):
    found = report.verdicts([_section(tmp_path, 3)], quick=True)
    assert [v.result for v in found] == ["FAIL", "pass", "not checked (quick run)", "not run"]
    assert found[0].ours == "2.5 mm" and found[0].criterion == "error ≤ 1 mm"
    assert found[1].ours == "0.25 = 1 s / 4 s"
    assert [v.result for v in report.verdicts([_section(tmp_path, 3)])][2] == "FAIL"


def test_a_truncated_table_says_so_and_links_its_csv(tmp_path):
    md, page = report.write([_section(tmp_path, 72)], tmp_path, total_seconds=1.0)
    html = page.read_text()
    assert f"the first {report.MAX_ROWS} of its 72 rows (all of them in <a href='study_demo.csv'>" \
        in html
    assert html.count("<tr>") == 1 + 4 + (1 + report.MAX_ROWS) + 1 + 3  # verdict, CSV, numbers
    assert "<div class='scroll'><table>" in html  # wide tables scroll inside their box
    assert f"first {report.MAX_ROWS} of 72 rows shown" in md.read_text()
    # the verdict comes first, the detailed numbers last
    assert html.index("id='verdict'") < html.index("id='figures'") < html.index("id='numbers'")
    assert "Verdict: 1 of 4 claims pass, 2 fail, 1 not checked" in html


def test_claim_needs_a_criterion():
    with pytest.raises(ValueError, match="at_most, at_least"):
        report.Claim("x", "y", key="k")


@pytest.mark.parametrize("name", figures.steps())
def test_every_step_declares_its_claims_and_labels(name):
    """A new step adds rows to the verdict: its module declares CAPTION, CLAIMS and NUMBERS."""
    section = report.section_for(name, [], 0.0)
    assert section.caption and section.claims and section.labels, name
    for label, unit in section.labels.values():
        assert label and isinstance(unit, str)


@pytest.mark.parametrize("name", figures.steps())
def test_every_step_captions_its_figures(name):
    """Each figure's caption says what it shows and what to look for, not its file name."""
    captions = report.section_for(name, [], 0.0).captions
    assert captions, name
    for file, caption in captions.items():
        assert file.startswith(name.split("_")[0]) and file.endswith((".png", ".gif")), file
        assert len(caption) > 80 and "Look for" in caption or file.endswith(".gif"), file


def test_an_image_without_a_caption_is_refused(tmp_path):
    stray = tmp_path / "fig02_other.png"
    stray.write_bytes(b"")
    with pytest.raises(ValueError, match="fig02_other.png without a caption"):
        report.section_for("fig02_aligned", [stray], 0.0)


def test_header_gives_the_run_conditions(tmp_path):
    conditions = report.RunConditions.now().ended()
    md, _ = report.write([_section(tmp_path, 3)], tmp_path, 1.0, conditions=conditions)
    head = md.read_text().split("## Verdict")[0]
    for fact in (conditions.commit, conditions.cpu, f"{conditions.cores} cores", "load",
                 "CasADi", "Pinocchio", "MuJoCo", "NumPy", "Python", metadata.version("casadi")):
        assert fact in head, fact


def test_the_commit_is_that_of_the_clone():
    """Run from a clone (as the tests are), the header's commit is the clone's HEAD."""
    clone = Path(__file__).resolve().parent.parent
    head = subprocess.run(["git", "-C", str(clone), "rev-parse", "--short=12", "HEAD"],
                          capture_output=True, text=True)
    if head.returncode != 0 or not (clone / ".git").exists():
        pytest.skip("the tests do not run from a git clone")
    assert report.RunConditions.now().commit.startswith(head.stdout.strip())


def test_claims_by_kind_and_what_fails_a_run(tmp_path):
    section = _section(tmp_path, 3)
    section.claims = [
        report.Claim("a paper claim", "Section 9", key="study_demo: a", at_most=2.0),
        report.Claim("a speed target", "ours", key="study_demo: b", at_most=1.0, kind="speed",
                     also=("study_demo: a",)),
        report.Claim("by construction", "ours", key="study_demo: a", at_most=2.0,
                     kind="consistency")]
    found = report.verdicts([section])
    assert [v.result for v in found] == ["pass", "FAIL", "pass"]
    assert found[1].ours == "4 s (part: 1 s)"  # the number of ``also`` beside the value
    assert not report.failed([section])  # a missed speed target does not fail the run
    section.claims[2] = report.Claim("by construction", "ours", key="study_demo: a",
                                     at_most=0.5, kind="consistency")
    assert report.failed([section])
    text = report.write([section], tmp_path, 1.0)[0].read_text()
    assert text.index("### The paper's claims") < text.index("### Speed targets") \
        < text.index("### Consistency checks")
    with pytest.raises(ValueError, match="kind"):
        report.Claim("x", "y", key="k", at_most=1.0, kind="other")


def test_a_skipped_step_says_what_enables_it(tmp_path, monkeypatch):
    def absent(name):
        raise metadata.PackageNotFoundError(name)

    monkeypatch.setattr(figures.metadata, "distribution", absent)
    with pytest.raises(figures.StepSkipped) as why:
        figures.run("fig_panda_mobile_base", tmp_path)
    assert "example-robot-data" in str(why.value)
    assert "python3 -m pip install -e '.[robots]'" in str(why.value)


def test_a_failing_step_does_not_lose_the_others(tmp_path, monkeypatch):
    """The run goes on past a failing step; the report names it with its one-line error and
    the exit code is 1; a skipped step is listed with its reason."""
    original = figures.run

    def flaky(name, out, quick=False, quiet=False):
        if name == "fig03_generic":
            raise RuntimeError("boom\nsecond line")
        if name == "fig04_generic":
            raise figures.StepSkipped("needs the optional package demo")
        return original(name, out, quick=quick, quiet=quiet)

    monkeypatch.setattr(figures, "run", flaky)
    out = tmp_path / "r"
    code = cli.main(["reproduce", "--only", "fig02", "fig03", "fig04", "--quick", "--quiet",
                     "--jobs", "1", "--out", str(out)])   # in this process: the patch holds
    assert code == 1
    text = (out / "report.md").read_text()
    assert "| fig03_generic | FAILED | RuntimeError: boom second line |" in text
    assert "| fig04_generic | skipped | needs the optional package demo |" in text
    assert "1 step failed; 1 step skipped" in text
    assert "## Figure 2" in text and (out / "fig02_aligned.png").is_file()
    assert "**FAIL (step failed)**" in text and "**skipped**" in text
    assert "FAILED" in (out / "report.html").read_text()


def test_steps_run_two_at_a_time_and_the_report_keeps_their_order(tmp_path):
    """On worker processes, the report is that of the steps run one by one: the same sections
    in step order, with their numbers; the steps that time themselves are marked to run alone."""
    names = ["fig02", "fig03", "fig06"]
    out = {jobs: tmp_path / f"jobs{jobs}" for jobs in (1, 2)}
    for jobs, folder in out.items():
        assert cli.main(["reproduce", "--only", *names, "--quick", "--quiet", "--jobs",
                         str(jobs), "--out", str(folder)]) == 0
    reports = [(folder / "report.md").read_text() for folder in out.values()]
    heads = [[line for line in text.splitlines() if line.startswith("## ")] for text in reports]
    assert heads[0] == heads[1] and len(heads[0]) >= 3
    for name in ("fig02_aligned", "fig03_generic", "fig06_initial"):
        numbers = [json.loads((folder / f"{name}.json").read_text()) for folder in out.values()]
        assert numbers[0].keys() == numbers[1].keys()
        for key, value in numbers[0].items():
            assert np.allclose(value, numbers[1][key], rtol=1e-9, atol=1e-12), key
    assert figures.runs_alone("study_speed") and figures.runs_alone("study_receding")
    assert not figures.runs_alone("fig02_aligned")
    with pytest.raises(SystemExit):
        cli.main(["reproduce", "--jobs", "0"])


def test_python_m_figures_runs_the_steps_once(tmp_path):
    """``python -m symse3.figures``, with its steps on worker processes, runs each step once
    and exits 0."""
    out = tmp_path / "r"
    proc = subprocess.run([sys.executable, "-m", "symse3.figures", "--only", "fig02", "fig06",
                           "--quick", "--quiet", "--out", str(out)], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in out.glob("*.json")) == ["fig02_aligned.json",
                                                         "fig06_initial.json"]
