"""Differential inverse kinematics and redundancy resolution along a sampled curve (eqs. 21, 26).

Paper Section 6.2.3, steps (4)-(5): a De Casteljau curve is sampled and held as a piecewise screw
motion ``gamma_r(t_k + s) = g_k exp(s V_k)`` (eqs. 24-25); each screw motion is inverted,

    q_{k+1} = q_k + J^#(q_k) V_k dt                                        (eq. 26)

and the feedforward torque follows from eq. (22). Here J is the body Jacobian of the tip
(``g^-1 gdot = J qdot``, rows (omega, v)) and the joint rate on sample interval k is

    qdot = J^# (V_k - K e_k / dt) + (I - J^# J) z,    z = -k0 c W^-1 grad psi(q)   (eqs. 21, 26)

* ``J^#`` (the weighted, damped pseudoinverse), the null-space term ``z`` and the objectives
  psi: :mod:`symse3.redundancy`.
* Feedback: ``e_k = log(gamma_r(t_k)^-1 g(q_k))`` (body-frame pose error) subtracted with gain K
  per sample (K = 1: the first-order error is removed in one step), so the drift of the
  integration stays bounded instead of accumulating.
* Integration on each interval: ``"rk4"`` (default) integrates ``qdot(q)`` with the twist held
  constant, i.e. inverts the screw motion of eq. (25) to fourth order; ``"euler"`` is eq. (26)
  as printed.

The whole pass is one ``casadi.Function`` (:func:`pass_function`, a ``mapaccum`` of the step
over the samples) that code-generates to C (:func:`compiled_pass`). :func:`track` is the user
entry point; it adds joint velocities and accelerations by finite differences on the joint
space and the feedforward torque of eq. (22), ``tau = M(q) ddq + C(q, dq) dq + g(q)``.
The symbolic step, pass and measure Functions live in :mod:`symse3.ik._steps` (re-exported
here); this module holds the options, the result and :func:`track`.

Base yaw and arm joint 1 are coaxial on the mobile manipulator: two equal columns of J. The
pseudoinverse splits their common rate in the ratio of the inverse weights; J J^T stays full
rank (8 independent columns of 9).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from symse3._checks import check_real
from symse3.casteljau import Curve, SampledCurve, sample_and_hold
from symse3.ik._steps import (
    _GAINS,
    INTEGRATORS,
    _mu_function,
    compiled_pass,
    joint_rate,
    measures_function,
    pass_function,
    step_function,
)
from symse3.redundancy import (
    OBJECTIVES,
    WEIGHTINGS,
    objective,
    singularity_damping,
    weighted_pseudoinverse,
)

__all__ = ["OBJECTIVES", "INTEGRATORS", "WEIGHTINGS", "Settings", "IKResult", "objective",
           "weighted_pseudoinverse", "singularity_damping", "joint_rate", "step_function",
           "pass_function", "compiled_pass", "measures_function", "track"]


# ------------------------------------------------------------------------------------------
# settings and result
# ------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Settings:
    """Options of an IK pass, eqs. (21) and (26) (module docstring for the formulas).

    ``weights``: "inertia" (W = diag(M(q)), default), "identity" (Moore-Penrose, eq. 26) or nq
    positive constant weights; ``weight_factors`` (nq positive, default ones) multiply them, e.g.
    to penalise the slower base further. ``objective``: one of OBJECTIVES, None, or a mapping
    {name: weight} for a weighted sum (e.g. ``{"condition": 1, "joint_limits": 5}``); ``k0``
    (1/s) its gain. ``feedback_gain`` K in [0, 2) per sample. ``damping`` (lambda0) and ``mu0`` the
    damping rule; ``length`` (m) the characteristic length l; ``integrator`` "rk4" or "euler".

    Attributes
    ----------
    weights : "inertia", "identity" or (nq,) array_like
        The weights W of the pseudoinverse.
    weight_factors : (nq,) array_like, optional
        Positive factors on W.
    objective : str, mapping or None
        One of OBJECTIVES, ``{name: weight}``, or None.
    k0 : float
        Gain of the null-space descent (1/s), >= 0.
    feedback_gain : float
        K in [0, 2), per sample.
    damping, mu0 : float
        The damping rule: lambda0 >= 0 and the threshold in (0, 1].
    length : float
        Characteristic length l (m), > 0.
    integrator : {"rk4", "euler"}

    Examples
    --------
    >>> Settings(objective={"condition": 1, "joint_limits": 5}).objective_key()
    'condition_joint_limits'
    """

    weights: object = "inertia"
    weight_factors: object = None
    objective: object = "condition"
    k0: float = 2.0
    feedback_gain: float = 1.0
    damping: float = 0.1
    mu0: float = 0.02
    length: float = 0.5
    integrator: str = "rk4"

    def objective_weights(self) -> dict[str, float]:
        """The objective as {name: weight} (empty for None); ValueError if invalid.

        Returns
        -------
        dict of str to float

        Raises
        ------
        ValueError
            An unknown name, an empty mapping, or a negative or non-finite weight.
        """
        obj = self.objective
        if obj is None:
            return {}
        if isinstance(obj, str):
            obj = {obj: 1.0}
        if not isinstance(obj, dict) or not obj:
            raise ValueError(f"objective: expected one of {OBJECTIVES}, None or a non-empty "
                             f"mapping of them to weights, got {self.objective!r}")
        unknown = [k for k in obj if k not in OBJECTIVES]
        if unknown:
            raise ValueError(f"objective: unknown {unknown}; expected names in {OBJECTIVES}")
        weights = {k: check_real(v, f"objective[{k!r}]") for k, v in obj.items()}
        if any(v < 0 for v in weights.values()):
            raise ValueError(f"objective: expected non-negative weights, got {weights}")
        return weights

    def checked(self, nq: int) -> tuple[str, np.ndarray, np.ndarray]:
        """(weighting, factors (nq,), gains (5 + len(OBJECTIVES),)) after validation;
        ValueError if invalid.

        Parameters
        ----------
        nq : int
            Number of joints.

        Returns
        -------
        tuple
            ``(weighting, factors, gains)``: ``"inertia"`` or ``"constant"``, the weight factors
            (nq,), and (feedback_gain, k0, damping, mu0, length, objective weights...).

        Raises
        ------
        ValueError
            Any option out of range (see the class attributes).
        """
        objective_weights = self.objective_weights()
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"integrator: expected one of {INTEGRATORS}, "
                             f"got {self.integrator!r}")
        if isinstance(self.weights, str):
            if self.weights not in ("inertia", "identity"):
                raise ValueError("weights: expected 'inertia', 'identity' or nq positive "
                                 f"numbers, got {self.weights!r}")
            weighting = "inertia" if self.weights == "inertia" else "constant"
            base = np.ones(nq)
        else:
            weighting, base = "constant", _positive(self.weights, nq, "weights")
        factors = base * (np.ones(nq) if self.weight_factors is None
                          else _positive(self.weight_factors, nq, "weight_factors"))
        gains = np.array([check_real(getattr(self, name), name) for name in _GAINS])
        if not 0.0 <= gains[0] < 2.0:
            raise ValueError(f"feedback_gain: expected K in [0, 2) (stable per-sample "
                             f"contraction 1 - K), got {gains[0]}")
        if gains[1] < 0 or gains[2] < 0:
            raise ValueError(f"k0, damping: expected non-negative numbers, got {gains[1:3]}")
        if not 0.0 < gains[3] <= 1.0:
            raise ValueError(f"mu0: expected a threshold in (0, 1], got {gains[3]}")
        if gains[4] <= 0:
            raise ValueError(f"length: expected a positive length in m, got {gains[4]}")
        psi = [objective_weights.get(name, 0.0) for name in OBJECTIVES]
        return weighting, factors, np.concatenate([gains, psi])

    def objective_key(self) -> str | None:
        """The structural part of the objective: included names joined by '_' (or None).

        Returns
        -------
        str or None

        Raises
        ------
        ValueError
            As :meth:`objective_weights`.
        """
        names = [n for n in OBJECTIVES if n in self.objective_weights()]
        return "_".join(names) or None


def _positive(x, n: int, name: str) -> np.ndarray:
    try:
        a = np.asarray(x, dtype=float).reshape(-1)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name}: expected {n} positive numbers, got {x!r}") from err
    if a.shape != (n,) or not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise ValueError(f"{name}: expected {n} finite positive numbers, got {a.tolist()}")
    return a


@dataclass
class IKResult:
    """The result of :func:`track` on the sample times ``times`` (K+1,).

    ``q, dq, ddq, tau`` (K+1, nq): joints, their rates and accelerations (second-order finite
    differences on the joint space), feedforward torque of eq. (22). ``ee`` (K+1, 4, 4): the
    end-effector poses g(q_k); ``reference`` (K+1, 4, 4) the samples gamma_r(t_k);
    ``pose_error`` (K+1, 6) = log(gamma_r^-1 g(q)); ``pose_error_angle`` (rad) and
    ``pose_error_translation`` (m, = |p(q) - p_r|) its sizes. ``condition``,
    ``manipulability`` (K+1,): the Frobenius condition number and sqrt(det B) of the normalised
    Jacobian; ``mu`` the damping measure, ``damped`` where damping was active.
    ``limit_violation``: the largest excursion (rad or m) of a joint beyond its limits (0 if
    none).



    Examples
    --------
    >>> from symse3 import casteljau
    >>> from symse3.robot import mobile_manipulator
    >>> robot, q0 = mobile_manipulator(), np.array([0, 0, 0, 0, 0.5, -2.2, 0.3, 0.8, 0.2])
    >>> still = casteljau.cubic(robot.fk(q0), np.zeros(6), robot.fk(q0), np.zeros(6), "screw")
    >>> res = track(robot, still, q0, 0.1)
    >>> res.times.shape, res.q.shape, res.ee.shape, res.pose_error.shape
    ((11,), (11, 9), (11, 4, 4), (11, 6))
    """

    times: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    tau: np.ndarray
    ee: np.ndarray
    reference: np.ndarray
    pose_error: np.ndarray
    pose_error_angle: np.ndarray
    pose_error_translation: np.ndarray
    condition: np.ndarray
    manipulability: np.ndarray
    mu: np.ndarray
    damped: np.ndarray
    limit_violation: float
    settings: Settings


# ------------------------------------------------------------------------------------------
# user entry point
# ------------------------------------------------------------------------------------------

def _sampled(curve, dt) -> SampledCurve:
    if isinstance(curve, SampledCurve):
        if dt is not None and not np.allclose(np.diff(curve.times)[:-1], float(dt)):
            raise ValueError("dt: the sampled curve has its own sampling period; pass dt=None")
        return curve
    if isinstance(curve, Curve):
        if dt is None:
            raise ValueError("dt: a sampling period is needed to sample and hold a Curve")
        return sample_and_hold(curve, dt)
    raise ValueError(f"curve: expected a casteljau Curve or SampledCurve, got "
                     f"{type(curve).__name__}")


def _second_order_rates(times, q):
    """dq, ddq at the samples: second-order finite differences on the joint space."""
    if len(times) < 3:
        dq = np.gradient(q, times, axis=0)
        return dq, np.zeros_like(q)
    dq = np.gradient(q, times, axis=0, edge_order=2)
    return dq, np.gradient(dq, times, axis=0, edge_order=2)


def track(robot, curve, q0, dt=None, *, compiled: bool = False, **options) -> IKResult:
    """Invert the robot along a curve: eq. (26) with the redundancy resolution of eq. (21),
    and the joint-space feedforward torque of eq. (22) (paper Section 6.2.3, steps 4-5).

    ``curve``: a :class:`~symse3.casteljau.Curve` (sampled and held with period ``dt``,
    eqs. 24-25) or a :class:`~symse3.casteljau.SampledCurve`. ``q0``: the initial joints
    (within the limits; fk(q0) should be the curve's start, a mismatch is fed back). Options:
    the fields of :class:`Settings` (``weights``, ``weight_factors``, ``objective``, ``k0``,
    ``feedback_gain``, ``damping``, ``mu0``, ``length``, ``integrator``). ``compiled=True``
    runs the pass in generated C (:func:`compiled_pass`) instead of CasADi's virtual machine.
    Raises ValueError for bad input or a non-finite result.

    Parameters
    ----------
    robot : symse3.robot.Robot
        The robot.
    curve : symse3.casteljau.Curve or symse3.casteljau.SampledCurve
        The end-effector reference, as poses of the tip frame.
    q0 : (nq,) array_like
        Initial joints (rad or m), within the limits.
    dt : float, optional
        Sampling period (s) for a Curve; None for a SampledCurve.
    compiled : bool
        Run the pass in generated C.
    **options
        Fields of :class:`Settings`.

    Returns
    -------
    IKResult
        At the K+1 sample times: joints (K+1, nq), poses (K+1, 4, 4), pose errors (K+1, 6) in
        (omega, v) order, feedforward torques (K+1, nq), and the measures.

    Raises
    ------
    ValueError
        A curve of the wrong type, dt missing or superfluous, q0 outside the limits or not
        finite, invalid options, or non-finite joints (a singularity with the damping off).
    symse3.codegen.CompilerNotFound, symse3.codegen.CompileError
        With ``compiled=True`` and no working C compiler.

    Examples
    --------
    >>> import numpy as np
    >>> from symse3 import casteljau, se3
    >>> from symse3.robot import mobile_manipulator
    >>> robot = mobile_manipulator()
    >>> q0 = np.array([0, 0, 0, 0, 0.5, -2.2, 0.3, 0.8, 0.2])
    >>> g0 = robot.fk(q0)
    >>> curve = casteljau.cubic(g0, np.zeros(6), g0 @ se3.exp([0, 0, 0.3, 0.2, 0, 0]),
    ...                         np.zeros(6), "screw", T=2.0)
    >>> res = track(robot, curve, q0, 0.05)
    >>> res.q.shape, bool(res.pose_error_translation.max() < 1e-6)
    ((41, 9), True)
    """
    settings = Settings(**options)
    weighting, factors, gains = settings.checked(robot.nq)
    sampled = _sampled(curve, dt)
    q0 = robot._check_numeric(q0, "q0")
    if np.any(q0 < robot.lower) or np.any(q0 > robot.upper):
        bad = [n for n, v, lo, hi in zip(robot.joint_names, q0, robot.lower, robot.upper,
                                          strict=True) if not lo <= v <= hi]
        raise ValueError(f"q0: joints outside their limits: {', '.join(bad)}")
    steps = len(sampled.twists)
    args = (robot, steps, settings.objective_key(), weighting, settings.integrator)
    f = compiled_pass(*args) if compiled else pass_function(*args)
    p = np.concatenate([gains, factors])
    poses = np.hstack(sampled.poses)
    h = np.diff(sampled.times).reshape(1, -1)
    Q, E = (np.array(x) for x in f(q0, poses, sampled.twists.T, h, p))
    if not (np.all(np.isfinite(Q)) and np.all(np.isfinite(E))):
        raise ValueError("track: the IK pass produced non-finite joints (a singularity with "
                         "damping = 0?)")
    q, err = Q.T, E.T
    times = sampled.times
    n = len(times)
    dq, ddq = _second_order_rates(times, q)
    tau = np.array(robot.function("inverse_dynamics").map(n)(q.T, dq.T, ddq.T)).T
    ee = np.array(robot.function("fk").map(n)(q.T)).reshape(4, n, 4).transpose(1, 0, 2)
    cond, manip = (np.array(x).ravel() for x in measures_function(robot, float(gains[4])).map(n)(
        q.T))
    mu, lam2 = (np.array(x).ravel() for x in _mu_function(robot, weighting).map(n)(q.T, p))
    excess = np.maximum(q - robot.upper, robot.lower - q)
    return IKResult(
        times=times, q=q, dq=dq, ddq=ddq, tau=tau, ee=ee, reference=sampled.poses,
        pose_error=err, pose_error_angle=np.linalg.norm(err[:, :3], axis=1),
        pose_error_translation=np.linalg.norm(ee[:, :3, 3] - sampled.poses[:, :3, 3], axis=1),
        condition=cond, manipulability=manip, mu=mu, damped=lam2 > 0,
        limit_violation=float(max(excess.max(), 0.0)), settings=settings)
