"""Scenario data of Figures 9-10 and of the control study (paper Sections 4, 5, 6.3), in one place.

Everything runs on the mobile manipulator (``symse3.robot.mobile_manipulator``) from the
configuration of Figure 6 (``sim.PAPER_Q0``); every reference is a De Casteljau cubic that starts
at the end-effector pose of that configuration, T = 6 s, simulated at 1 kHz by
``symse3.sim.simulate`` (controller held over each step, RK4, exact reference table).

* References (:data:`REFERENCES`): ``"fig2"`` the paper's "like that of Figure 2" (the reference
  of Figures 7 and 10: 1.2 m along x, 150 deg, double geodesic; ``sim.paper_reference``),
  ``"generic"`` (a screw cubic with a 60 deg rotation about a generic axis and boundary
  velocities in no particular direction), ``"large_rotation"`` (170 deg about (1, 1, 1)/sqrt 3,
  chosen so that the differential IK stays inside the joint limits and away from singularities).
* Initial errors: :data:`INITIAL_ERROR` (arm joints, ``sim.PAPER_INITIAL_ERROR``: the end effector
  starts 17.2 deg / 5.7 cm off) and twice that for Figure 9 (34.8 deg / 11.5 cm, visible).
* Gains: :data:`TUNED` (K1 = K2 = 16 I, KD = 8 I: every error axis critically damped at 4 rad/s;
  the simulator's defaults) and :data:`HIGH` (100 I, 100 I, 20 I: 10 rad/s).
* Figure 10 (:data:`FIG10_CASES`): the pseudoinverse of eq. (20) is Moore-Penrose (W = I,
  ``weighting="constant"``), with high gains; then the same gains with the base joints' weights
  x100; then tuned gains with the heavy base.
* Disturbances of the study (:data:`DISTURBANCES`): none, odometry drift (2 cm/s in x and y,
  0.57 deg/s in yaw, plus a 3 % scale error), a first-order lag of the base actuators (T = 0.2 s:
  bandwidth 0.8 Hz, "one or two orders of magnitude slower than the arm", whose actuators are
  ideal), and both.
* Limits (study_limits): :data:`STIFF` gains (900 I, 900 I, 60 I: 30 rad/s, high but stable,
  asking for twice the effort limits at the start), the limit cases :data:`LIMIT_CASES` (ideal
  controller and plant; ideal controller on a plant with hard stops and saturating actuators;
  the controller's limit handling on that plant) and the reference through the wrist
  singularity (:func:`singular_reference`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from symse3 import casteljau, control, ik, se3, sim, so3
from symse3.robot import mobile_manipulator

Q_START = sim.PAPER_Q0
DT = 1e-3
DURATION = 6.0
#: quick mode: short horizon, and CasADi's virtual machine instead of generated C (no compiler
#: run: a 1 s run takes about 0.1 s either way).
QUICK_DURATION = 1.0

INITIAL_ERROR = sim.PAPER_INITIAL_ERROR
FIG9_INITIAL_ERROR = 2.0 * sim.PAPER_INITIAL_ERROR

_I3, _I6 = np.eye(3), np.eye(6)
TUNED = dict(K1=16.0 * _I3, K2=16.0 * _I3, KD=8.0 * _I6)
HIGH = dict(K1=100.0 * _I3, K2=100.0 * _I3, KD=20.0 * _I6)
STIFF = dict(K1=900.0 * _I3, K2=900.0 * _I3, KD=60.0 * _I6)
#: weight factor of the three base joints (x, y, yaw) in the "heavy base" cases
BASE_WEIGHT = 100.0

WORKSPACE = "workspace-dynamic"  # Figures 9, 10: the pull-back that realises Prop. 3 exactly


def base_weights(factor: float) -> np.ndarray:
    """Weight factors w of the pseudoinverse: ``factor`` on the base joints, 1 on the arm."""
    return np.array([factor] * 3 + [1.0] * 6)


@dataclass(frozen=True)
class Fig10Case:
    key: str
    label: str
    gains: dict
    base_weight: float
    weighting: str = "constant"

    def sim_gains(self) -> sim.Gains:
        return sim.Gains(**self.gains, weights=base_weights(self.base_weight))


FIG10_CASES = (
    Fig10Case("high", "(a) high gains, Moore-Penrose (W = I)", HIGH, 1.0),
    Fig10Case("high_heavy_base", f"(b) high gains, base weight x{BASE_WEIGHT:g}", HIGH,
              BASE_WEIGHT),
    Fig10Case("tuned_heavy_base", f"(c) tuned gains, base weight x{BASE_WEIGHT:g}", TUNED,
              BASE_WEIGHT),
)


@dataclass(frozen=True)
class ReferenceCase:
    """A De Casteljau cubic from fk(Q_START): world-frame translation and rotation vector of the
    final pose relative to the start, spatial position velocities and body angular velocities
    at both ends (as in figures/_robot_draw.py)."""

    key: str
    label: str
    translation: tuple
    rotation_axis: tuple
    rotation_deg: float
    pdot0: tuple
    pdotf: tuple
    omega0: tuple
    omegaf: tuple
    structure: str = "double_geodesic"
    T: float = DURATION

    def curve(self, robot) -> casteljau.Curve:
        g0 = robot.fk(Q_START)
        axis = np.asarray(self.rotation_axis, dtype=float)
        Rf = so3.exp(np.radians(self.rotation_deg) * axis / np.linalg.norm(axis)) @ g0[:3, :3]
        gf = se3.pose(Rf, g0[:3, 3] + np.asarray(self.translation))
        X0 = np.concatenate([self.omega0, g0[:3, :3].T @ np.asarray(self.pdot0)])
        Xf = np.concatenate([self.omegaf, Rf.T @ np.asarray(self.pdotf)])
        return casteljau.cubic(g0, X0, gf, Xf, self.structure, self.T)


#: key -> (label, curve builder robot -> Curve)
REFERENCES = {
    "fig2": ("Fig. 2-like: 1.2 m along x, 150 deg (double geodesic)",
             lambda robot: sim.paper_reference(robot, q0=Q_START)),
    "generic": ReferenceCase(
        "generic", "generic: (0.8, 0.6, 0.15) m, 60 deg (screw)", (0.8, 0.6, 0.15),
        (0.3, 0.8, -0.5), 60.0, pdot0=(0.1, 0.15, 0.05), pdotf=(0.15, -0.1, 0.0),
        omega0=(0.1, 0.0, 0.05), omegaf=(0.0, 0.1, 0.0), structure="screw"),
    "large_rotation": ReferenceCase(
        "large_rotation", "large rotation: (0.6, 0.3, 0) m, 170 deg (double geodesic)",
        (0.6, 0.3, 0.0), (1.0, 1.0, 1.0), 170.0, pdot0=(0.15, 0.0, 0.0), pdotf=(0.1, 0.0, 0.0),
        omega0=(0.0, 0.0, 0.1), omegaf=(0.1, 0.0, 0.0)),
}


def reference_label(key: str) -> str:
    ref = REFERENCES[key]
    return ref[0] if isinstance(ref, tuple) else ref.label


@functools.cache
def robot():
    return mobile_manipulator()


@functools.cache
def reference(key: str) -> casteljau.Curve:
    ref = REFERENCES[key]
    return ref[1](robot()) if isinstance(ref, tuple) else ref.curve(robot())


DRIFT = dict(drift_rate=(0.02, 0.02, 0.01), drift_scale=0.03)
LAG = dict(base_lag=0.2)
DISTURBANCES = {
    "none": sim.Disturbances(),
    "drift": sim.Disturbances(**DRIFT),
    "lag": sim.Disturbances(**LAG),
    "drift+lag": sim.Disturbances(**DRIFT, **LAG),
}


@dataclass(frozen=True)
class _WithJoints:
    """A reference curve with the joint controller's IK reference (eq. 26) along it, sampled
    every DT from Q_START: ``sim.simulate`` takes the joints from ``joints(t)`` instead of
    running the same IK again for every run on the reference."""

    curve: casteljau.Curve
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray

    t0 = property(lambda self: self.curve.t0)
    T = property(lambda self: self.curve.T)

    def evaluate(self, t):
        return self.curve.evaluate(t)

    def twist(self, t):
        return self.curve.twist(t)

    def joints(self, t):
        k = np.rint((np.asarray(t) - self.curve.t0) / DT).astype(int)
        return self.q[k], self.dq[k], self.ddq[k]


@functools.cache
def _with_joints(key: str, compiled: bool) -> _WithJoints:
    """Reference ``key`` with its IK reference (generated C or the virtual machine)."""
    curve = reference(key)
    res = ik.track(robot(), curve, Q_START, DT, compiled=compiled)
    return _WithJoints(curve, res.q, res.dq, res.ddq)


def run(reference_key: str, controller: str = WORKSPACE, *, initial_error=INITIAL_ERROR,
        gains: sim.Gains | None = None, disturbances: sim.Disturbances | None = None,
        weighting: str = "inertia_diagonal", quick: bool = False,
        compiled: bool | None = None, **limits) -> sim.SimResult:
    """One closed-loop run of the scenario: from ``Q_START + initial_error`` along the reference
    (the joint controller's IK reference starts at Q_START), full horizon and generated C, or
    (quick) the first QUICK_DURATION seconds in CasADi's virtual machine; ``compiled`` chooses
    generated C or the virtual machine explicitly; ``limits``: ``limits``, ``limit_handling``,
    ``plant`` of ``sim.simulate`` (default: its defaults, limits on)."""
    curve = reference(reference_key)
    compiled = not quick if compiled is None else compiled
    if controller == "joint":    # the same IK reference for every run on this reference
        curve = _with_joints(reference_key, compiled)
    return sim.simulate(
        robot(), curve, controller, q0=Q_START + np.asarray(initial_error), dt=DT,
        duration=QUICK_DURATION if quick else curve.T, gains=gains or sim.Gains(**TUNED),
        disturbances=disturbances, weighting=weighting, q_reference0=Q_START,
        compiled=compiled, **limits)


#: key -> (label, simulate options): the limit cases of study_limits.
LIMIT_CASES = {
    "ideal": ("ideal controller, ideal plant",
              dict(limits=False, limit_handling=control.Limits.off())),
    "stops": ("ideal controller, plant with stops and saturation",
              dict(limits=True, limit_handling=control.Limits.off())),
    "handled": ("limit handling on, plant with stops and saturation",
                dict(limits=True, limit_handling=control.Limits())),
}


def singular_reference(robot, T: float = 4.0) -> tuple[np.ndarray, casteljau.Curve]:
    """(q_a, curve): a rest-to-rest screw cubic that turns the end effector about joint 5's axis
    from q5 = +0.5 to -0.5 rad with the arm L-shaped (q2 = q3 = 0, the base at the origin).
    Halfway the wrist is straight: joints 4 and 6 are aligned with the base yaw and joint 1, and
    the 9-joint Jacobian loses rank (no joint turns about the horizontal axis normal to joint
    5's), so the reference passes through a singularity of the whole robot."""
    qa = np.zeros(9)
    qa[7] = 0.5
    qb = qa.copy()
    qb[7] = -0.5
    return qa, casteljau.cubic(robot.fk(qa), np.zeros(6), robot.fk(qb), np.zeros(6), "screw", T)
