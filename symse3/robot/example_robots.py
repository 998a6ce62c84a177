"""The URDFs of the PyPI package ``example-robot-data`` (optional: ``pip install
example-robot-data``, about 400 MB of meshes and URDFs), found where pip installed them.

The package has no Python module: its files lie under ``cmeel.prefix/share/example-robot-data/
robots/``; :func:`folder` reads the location from the installed distribution's metadata.

``urdf("panda_description/urdf/panda.urdf")`` is the path of the Panda's URDF.
"""

from __future__ import annotations

import functools
from importlib import metadata
from pathlib import Path

__all__ = ["DISTRIBUTION", "available", "folder", "urdf", "urdfs"]

DISTRIBUTION = "example-robot-data"
_ROBOTS = "share/example-robot-data/robots/"


@functools.cache
def folder() -> Path | None:
    """The ``robots`` folder of the installed example-robot-data, or None if it is absent."""
    try:
        dist = metadata.distribution(DISTRIBUTION)
    except metadata.PackageNotFoundError:
        return None
    for f in dist.files or []:
        text = str(f).replace("\\", "/")
        if _ROBOTS in text:
            path = Path(str(dist.locate_file(text[: text.index(_ROBOTS) + len(_ROBOTS)])))
            return path if path.is_dir() else None
    return None


def available() -> bool:
    """Whether example-robot-data is installed."""
    return folder() is not None


def urdf(relative: str) -> Path:
    """The path of one of its URDFs, e.g. ``"panda_description/urdf/panda.urdf"``; ValueError
    (saying how to install it) if the package or the file is missing."""
    base = folder()
    if base is None:
        raise ValueError("example-robot-data is not installed: pip install example-robot-data "
                         "(or pip install -e '.[test]', which includes it)")
    path = base / relative
    if not path.is_file():
        raise ValueError(f"example-robot-data has no {relative!r}; its URDFs are "
                         f"{', '.join(urdfs()[:8])}, ...")
    return path


def urdfs() -> list[str]:
    """Every URDF of example-robot-data, relative to :func:`folder` (empty if absent)."""
    base = folder()
    return [] if base is None else sorted(str(p.relative_to(base)) for p in base.rglob("*.urdf"))
