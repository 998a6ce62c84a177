"""symse3: geometric motion control on SE(3) with CasADi.

Implements C. Altafini, "Geometric Motion Control for a Kinematically Redundant Robotic Chain:
Application to a Holonomic Mobile Manipulator", J. Robotic Systems 20(5), 2003.
Conventions (twist order (omega, v), Ad, ad, ad*): docs/conventions.md. The package's layers
and what each folder may import: docs/architecture.md.
"""

import importlib
import importlib.abc
import importlib.util
import sys

__version__ = "0.1.0"

#: Modules that moved into sub-packages, importable by their old names too (the same module
#: object: ``import symse3.sim_step`` is ``symse3.sim.step``).
MOVED = {"symse3.cfunction": "symse3.codegen.cfunction", "symse3.sim_step": "symse3.sim.step",
         "symse3.sim_run": "symse3.sim.run", "symse3.sim_mujoco": "symse3.sim.mujoco_plant"}


class _MovedModules(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds an old name of :data:`MOVED` and loads it as the module at its new place."""

    def find_spec(self, name, path=None, target=None):
        return importlib.util.spec_from_loader(name, self) if name in MOVED else None

    def create_module(self, spec):
        return importlib.import_module(MOVED[spec.name])

    def exec_module(self, module):
        pass  # the module at the new place is already executed


if not any(isinstance(f, _MovedModules) for f in sys.meta_path):
    sys.meta_path.append(_MovedModules())


def __getattr__(name: str):
    """``symse3.sim_step`` etc. as attributes, as before the move."""
    if f"symse3.{name}" in MOVED:
        return importlib.import_module(f"symse3.{name}")
    raise AttributeError(f"module 'symse3' has no attribute {name!r}")
