"""Input checks without gaps: what is not real numbers of the right shape is refused with an
error that names the argument; what is, however large, is computed as Pinocchio computes it.

Patterns the other tests do not use: complex numbers, text, integers beyond a float, finite
numbers whose sums overflow, empty batches, rank-deficient matrices to project.
"""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest

from symse3 import se3, sim, so3
from symse3.robot import mobile_manipulator


@pytest.fixture(scope="module")
def robot():
    return mobile_manipulator()


@pytest.fixture(autouse=True)
def no_numpy_warnings():
    """A ComplexWarning or an overflow warning is a silent conversion: an error here."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


@pytest.mark.parametrize("call, fragment", [
    (lambda r: se3.exp(np.array([0, 0, 0.1j, 1, 0, 0])), "xi: expected real numbers"),
    (lambda r: so3.exp([0.1 + 0j, 0, 0]), "expected real numbers"),
    (lambda r: r.fk(np.zeros(9) + 1e-3j), "q: expected real numbers"),
    (lambda r: r.mass_matrix(np.zeros((2, 9), dtype=complex)), "q: expected real numbers"),
    (lambda r: se3.exp([0, 0, 0, 10**400, 0, 0]), "xi: a number is too large for a float"),
    (lambda r: r.fk([10**400] + [0] * 8), "q: a number is too large for a float"),
    (lambda r: se3.exp("000000"), "xi: expected a twist"),
    (lambda r: r.fk(["0"] * 9), "q: expected 9 numbers, got text"),
])
def test_what_is_not_real_numbers_is_refused(robot, call, fragment):
    with pytest.raises(ValueError, match=fragment):
        call(robot)


def test_finite_numbers_whose_sums_overflow_are_computed(robot):
    """1e308 + 1e308 overflows; each entry is finite: the map is evaluated, as by Pinocchio."""
    xi = np.array([0.0, 0.0, 0.0, 1e308, 1e308, 0.0])
    g = se3.exp(xi)
    assert np.array_equal(g[:3, 3], pin.exp6(se3.to_pin(xi)).translation)
    batch = se3.exp(np.tile(xi, (3, 1)))
    assert np.array_equal(batch[:, :3, 3], np.tile(g[:3, 3], (3, 1)))
    # the joint angles are finite: the result is not (cos and sin of 1e308 are, the base
    # translation is, and the chain adds them): an error about the result, never IndexError
    q = np.full(9, 1e308)
    try:
        pose = robot.fk(q)
    except ValueError as err:
        assert "result is not finite" in str(err)
    else:
        assert np.isfinite(pose).all()


@pytest.mark.parametrize("method, args, tail", [
    ("fk", 1, (4, 4)), ("jacobian", 1, (6, 9)), ("mass_matrix", 1, (9, 9)), ("bias", 2, (9,)),
    ("forward_dynamics", 3, (9,)), ("kinetic_energy", 2, ()), ("potential_energy", 1, ()),
])
def test_empty_batches_give_empty_results(robot, method, args, tail):
    for lead in [(0,), (2, 0)]:
        out = getattr(robot, method)(*[np.zeros((*lead, 9))] * args)
        assert out.shape == (*lead, *tail)
    assert se3.exp(np.zeros((0, 6))).shape == (0, 4, 4)  # as the group maps


def test_text_is_not_a_time():
    with pytest.raises(ValueError, match="duration: expected a number, got the text '1'"):
        sim.simulate(duration="1")


def test_robot_motion_refuses_a_text_horizon(robot):
    from symse3 import ocp

    with pytest.raises(ValueError, match="T: expected a number, got the text '4'"):
        ocp.solve_robot_motion(robot, np.zeros(9), robot.fk(np.zeros(9)), T="4")


@pytest.mark.parametrize("M", [np.zeros((3, 3)), np.diag([1.0, 1.0, 0.0]),
                               np.outer([1.0, 2.0, 3.0], [0.0, 1.0, 1.0])])
def test_projecting_a_rank_deficient_matrix_is_refused(M):
    with pytest.raises(ValueError, match="R: rank-deficient matrix"):
        so3.project(M)
    g = np.eye(4)
    g[:3, :3] = M
    with pytest.raises(ValueError, match="rank-deficient"):
        se3.project(g)


def test_a_row_vector_is_a_batch_of_one_as_documented():
    """docs/conventions.md: (n,) and (n, 1) are one vector, (1, n) a batch of one."""
    xi = np.array([0.1, -0.2, 0.3, 1.0, 2.0, 3.0])
    assert se3.exp(xi.reshape(6, 1)).shape == (4, 4)
    one = se3.exp(xi.reshape(1, 6))
    assert one.shape == (1, 4, 4) and np.array_equal(one[0], se3.exp(xi))
