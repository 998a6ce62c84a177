"""The reproduction report and the speed step of ``symse3 reproduce``."""

import csv
import json

from symse3 import report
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
    md, page = report.write([section], tmp_path, total_seconds=2.0)
    text = md.read_text()
    assert "| study_speed | speedup_SE3_exp |" in text
    assert "![study_speed](study_speed.png)" in text and "in 2 s" in text
    assert "<img src='study_speed.png'" in page.read_text()
