"""The result of a closed-loop run (:func:`symse3.sim.simulate`): its signals, summary and
replay."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SimResult"]


@dataclass
class SimResult:
    """The result of :func:`simulate` on ``times`` (K+1,) = k dt.

    ``q, dq`` (K+1, n): the true joints and rates; ``q_measured`` (K+1, n) what the robot's
    sensors report (drift included); ``tau`` (K, n): the commanded torque, held on
    [t_k, t_k+1) (clipped by the controller's saturation); ``tau_unclipped`` (K, n) the
    controller's torque before clipping; ``tau_applied`` (K, n) the actuators' torque at t_k
    (lag, and saturation when the plant has limits); ``limit_time`` (n): seconds each joint
    spent beyond one of its limits, ``limit_excursion`` (n) its largest excursion beyond it
    (rad or m, 0 if none);
    ``f_ff, f_pd`` (K, 6): the workspace wrenches of eqs. (18), (19) (zero for the joint
    controller); ``pose_error_angle`` (rad), ``pose_error_translation`` (m) and ``phi``
    (K+1,): of gamma_r^-1 gamma (eq. 15) and eq. (17); ``ee``, ``reference`` (K+1, 4, 4): true
    end-effector and reference poses; ``drift`` (K+1, n); with ``record_every`` = k these hold
    every k-th state (and the last) and the steps that start there; ``wall_time``: seconds of
    the calls of the generated run (without building/compiling; with MuJoCo: of the whole loop);
    ``plant`` "symse3" or "mujoco", ``limits`` the plant's :class:`PlantLimits` (or None);
    ``ik``: the IKResult of the joint controller's reference (or None).
    """

    times: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    q_measured: np.ndarray
    tau: np.ndarray
    tau_applied: np.ndarray
    f_ff: np.ndarray
    f_pd: np.ndarray
    pose_error_angle: np.ndarray
    pose_error_translation: np.ndarray
    phi: np.ndarray
    ee: np.ndarray
    reference: np.ndarray
    drift: np.ndarray
    wall_time: float
    controller: str
    dt: float
    params: np.ndarray
    tau_unclipped: np.ndarray = None
    limit_time: np.ndarray = None
    limit_excursion: np.ndarray = None
    plant: str = "symse3"
    limits: object = None
    ik: object = None

    def replay(self, path, robot=None, **options):
        """This run as an offline interactive 3D replay (:func:`symse3.replay.replay`): the
        robot (by default the one simulated), the reference and executed end-effector paths,
        the reference's end as the goal. ``options``: those of :func:`symse3.replay.replay`.
        Returns the path."""
        from symse3.replay import replay

        robot = getattr(self, "_robot", None) if robot is None else robot
        if robot is None:
            raise ValueError("robot: this result does not know its robot; pass robot=")
        options = {"reference": self.reference, "executed": self.ee, "goal": self.reference[-1],
                   "title": f"{robot.name}: {self.controller} controller, {self.plant} plant",
                   **options}
        return replay(robot, self.times, self.q, path, **options)

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return (self.times[-1] - self.times[0]) / self.wall_time

    def summary(self) -> dict[str, float]:
        """Key numbers of the run: final, RMS and max pose error (rad, m; RMS over the sample
        times), peak |tau| over all joints and steps (commanded and before clipping), the largest
        joint-limit excursion (rad or m) and the longest time beyond a limit (s), and the wall
        time (s)."""
        a, t = self.pose_error_angle, self.pose_error_translation
        return {"final_angle": float(a[-1]), "final_translation": float(t[-1]),
                "rms_angle": float(np.sqrt(np.mean(a ** 2))),
                "rms_translation": float(np.sqrt(np.mean(t ** 2))),
                "max_angle": float(a.max()), "max_translation": float(t.max()),
                "peak_torque": float(np.abs(self.tau).max()),
                "peak_unclipped_torque": float(np.abs(self.tau_unclipped).max()),
                "max_limit_excursion": float(self.limit_excursion.max()),
                "max_limit_time": float(self.limit_time.max()), "wall_time": self.wall_time}
