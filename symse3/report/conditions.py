"""The conditions of a run, for the report's header: what was run, when, on what, how loaded.

A verdict on speed, or on anything a package update may change, is only worth its conditions:
the commit, the date, the CPU and its cores, the load at the start and the end of the run, and
the versions of the packages that compute the numbers.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import platform
import subprocess
import time
from importlib import metadata
from pathlib import Path

__all__ = ["RunConditions", "PACKAGES"]

#: distributions whose versions the header gives (PyPI names; ``pin`` is Pinocchio)
PACKAGES = {"Python": None, "symse3": "symse3", "CasADi": "casadi", "Pinocchio": "pin",
            "MuJoCo": "mujoco", "NumPy": "numpy", "matplotlib": "matplotlib"}
#: the top of the clone symse3 runs from, if it does (this file: symse3/report/conditions.py)
_REPO = Path(__file__).resolve().parents[2]


def _git(*args) -> subprocess.CompletedProcess:
    return subprocess.run(["git", "-C", str(_REPO), *args], capture_output=True, text=True,
                          timeout=10)


def _commit() -> str:
    """The commit of the clone symse3 runs from (with "+ local changes" when its tree differs
    from it); not that of another repository an installed symse3 happens to sit in."""
    try:
        top = _git("rev-parse", "--show-toplevel")
        if top.returncode != 0 or Path(top.stdout.strip()).resolve() != _REPO:
            return f"none (symse3 {_version()} not run from a git clone)"
        head = _git("rev-parse", "--short=12", "HEAD")
        dirty = _git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return "unknown (no git)"
    return head.stdout.strip() + (" + local changes" if dirty.stdout.strip() else "")


def _version() -> str:
    try:
        return metadata.version("symse3")
    except metadata.PackageNotFoundError:
        return "(unknown version)"


def _cpu() -> str:
    with contextlib.suppress(OSError):  # Linux only
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.partition(":")[2].strip()
    return platform.processor() or platform.machine()


def _load() -> float | None:
    try:
        return os.getloadavg()[0]
    except (OSError, AttributeError):  # not on every platform
        return None


def _versions() -> dict[str, str]:
    out = {}
    for label, dist in PACKAGES.items():
        if dist is None:
            out[label] = platform.python_version()
            continue
        try:
            out[label] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[label] = "not installed"
    return out


@dataclasses.dataclass(frozen=True)
class RunConditions:
    """What a run was made of: commit, start time (UTC), CPU, cores, 1-minute load average at
    its start and end, package versions.

    Examples
    --------
    >>> c = RunConditions.now().ended()
    >>> c.cores >= 1 and "CasADi" in c.versions and c.date.endswith("UTC")
    True
    """

    commit: str
    date: str
    cpu: str
    cores: int
    load_start: float | None
    load_end: float | None
    versions: dict

    @classmethod
    def now(cls) -> RunConditions:
        """The conditions at the start of a run (the end load is the start's until
        :meth:`ended`)."""
        load = _load()
        return cls(commit=_commit(), date=time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                   cpu=_cpu(), cores=os.cpu_count() or 1, load_start=load, load_end=load,
                   versions=_versions())

    def ended(self) -> RunConditions:
        """The same conditions with the load at the end of the run."""
        return dataclasses.replace(self, load_end=_load())

    def machine(self) -> str:
        """CPU, cores and load in one line."""
        load = ("load unknown" if self.load_start is None else
                f"load {self.load_start:.1f} at the start, {self.load_end:.1f} at the end")
        return f"{self.cpu}, {self.cores} cores, {load} (1-minute averages)"

    def packages(self) -> str:
        """The versions in one line."""
        return ", ".join(f"{k} {v}" for k, v in self.versions.items())
