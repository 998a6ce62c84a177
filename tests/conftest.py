"""Shared fixtures and hypothesis strategies for the SO(3)/SE(3) tests.

* ``rotvecs``, ``twists``, ``poses``, ``unit_axes``: hypothesis strategies (angles up to and
  including pi, with exact zero and tiny angles over-sampled, translations of unit size);
* ``clib``: the generated C of the public so3/se3 functions, compiled once per session.
"""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import settings
from hypothesis import strategies as st

from symse3 import codegen, se3, so3

# CasADi builds its Functions on first use, which can exceed hypothesis' default deadline.
# Under CI (CI=true) the examples are derandomised, so a landing run is reproducible; local runs
# keep exploring new examples.
settings.register_profile("symse3", deadline=None, print_blob=True)
settings.register_profile("symse3-ci", deadline=None, print_blob=True, derandomize=True)
settings.load_profile("symse3-ci" if os.environ.get("CI") else "symse3")

_coord = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)

#: unit 3-vectors (rejection of near-zero draws keeps the direction well defined)
unit_axes = (
    st.tuples(_coord, _coord, _coord)
    .map(np.array)
    .filter(lambda a: np.linalg.norm(a) > 0.1)
    .map(lambda a: a / np.linalg.norm(a))
)

#: rotation angles in [0, pi]; the singular and near-singular ones are drawn often
angles = st.one_of(
    st.sampled_from([0.0, 1e-12, 1e-8, 1e-4, np.pi - 1e-6, np.pi]),
    st.floats(0.0, np.pi),
)


def central_differences(fun, x, h: float = 1e-6):
    """Jacobian of a vector function by central differences (truncation ~h^2, rounding
    ~1e-16/h)."""
    cols = [(fun(x + h * e) - fun(x - h * e)) / (2 * h) for e in np.eye(len(x))]
    return np.array(cols).T


def rotvecs(max_angle: float = np.pi):
    """Rotation vectors theta * a with theta in [0, max_angle]."""
    return st.tuples(angles.filter(lambda t: t <= max_angle), unit_axes).map(
        lambda ta: ta[0] * ta[1])


#: translations (unit-size, the accuracy requirements are absolute for unit-size inputs)
translations = st.tuples(*[st.floats(-2.0, 2.0)] * 3).map(np.array)


def twists(max_angle: float = np.pi):
    """Twists (omega, v) with |omega| <= max_angle."""
    return st.tuples(rotvecs(max_angle), translations).map(np.concatenate)


#: poses exp(xi), rotation angles up to pi
poses = twists().map(se3.exp)

#: the public functions of one argument that are compiled to C for the tests
C_FUNCTIONS = {
    "so3_exp": so3.exp, "so3_log": so3.log, "so3_right_jacobian": so3.right_jacobian,
    "so3_right_jacobian_inv": so3.right_jacobian_inv, "so3_left_jacobian": so3.left_jacobian,
    "so3_left_jacobian_inv": so3.left_jacobian_inv, "se3_exp": se3.exp, "se3_log": se3.log,
    "se3_right_jacobian": se3.right_jacobian, "se3_right_jacobian_inv": se3.right_jacobian_inv,
    "se3_inv": se3.inv, "se3_Ad": se3.Ad, "se3_ad": se3.ad, "se3_coad": se3.coad,
}


@pytest.fixture(scope="session")
def clib(tmp_path_factory):
    """The generated C of ``C_FUNCTIONS`` (built once per session in a temporary directory)."""
    return codegen.build([f.function() for f in C_FUNCTIONS.values()], "symse3_test_core",
                         directory=tmp_path_factory.mktemp("clib"))
