"""Where a benchmark's figures go: ``docs/data/bench_<name>.json``, the one source of the pages.

Each benchmark script prints its tables and also records them here, with the conditions of the
run (date, CPU, cores, load at the start and the end, versions, number of rounds, and what its
ratios divide by what). The documentation build inserts the tables and numbers into the pages
(``docs/_hooks/numbers.py``: ``<!-- bench: NAME TABLE -->``, ``{{ bench NAME KEY }}``), so that a
figure is typed nowhere and two pages cannot disagree. Commit the JSON with the pages.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

from symse3.report.conditions import RunConditions

# benchmarks time optimised code: no quick (-O0) first build of a library missing from the cache
os.environ["SYMSE3_QUICK"] = "0"

DATA = Path(__file__).resolve().parent.parent / "docs" / "data"


class Run:
    """One benchmark run: start it before measuring, :meth:`save` after.

    ``ratio`` says what every ratio of the run divides by what, in words (one direction
    throughout: the reference's time over ours, above 1 when ours is faster); ``rounds`` how
    many rounds or repeats each median is over.
    """

    def __init__(self, name: str, ratio: str, rounds: str, command: str | None = None):
        self.name, self.ratio, self.rounds = name, ratio, rounds
        self.command = command or f"bench/bench_{name}.py"
        self.conditions = RunConditions.now()   # the same record as the report's header
        self.started = time.time()
        self.tables: dict[str, str] = {}
        self.numbers: dict[str, float] = {}

    def save(self, quick: bool = False) -> Path | None:
        """Write the JSON (not for a ``--quick`` run, whose figures are not the documented
        ones); returns its path."""
        if quick:
            return None
        DATA.mkdir(parents=True, exist_ok=True)
        c = self.conditions.ended()
        load = [None if v is None else round(v, 2) for v in (c.load_start, c.load_end)]
        record = {"script": self.command, "commit": c.commit, "date": c.date,
                  "seconds": round(time.time() - self.started, 1), "cpu": c.cpu,
                  "cores": c.cores, "load": load, "versions": c.versions,
                  "rounds": self.rounds, "ratio": self.ratio, "tables": self.tables,
                  "numbers": self.numbers}
        path = DATA / f"bench_{self.name}.json"
        path.write_text(json.dumps(record, indent=1, ensure_ascii=False) + "\n")
        return path


def markdown(columns: list[str], rows: list[list[str]], right_from: int = 1) -> str:
    """A markdown table; columns from ``right_from`` on are right-aligned (numbers)."""
    align = ["---" if k < right_from else "---:" for k in range(len(columns))]
    lines = ["| " + " | ".join(columns) + " |", "|" + "|".join(align) + "|"]
    lines += ["| " + " | ".join(map(str, row)) + " |" for row in rows]
    return "\n".join(lines)
