"""MuJoCo as an independent plant for the simulator's closed loop (``simulate(plant="mujoco")``).

The same generated controller (:func:`symse3.sim.controller_function`: the controller with its
measurement model, compiled to C) drives MuJoCo at the same rate: every dt it reads MuJoCo's
state, computes the torque, holds it as MuJoCo's control over one ``mj_step`` (RK4, the same time
step). The model is :func:`symse3.robot.to_mjcf` of the robot: with the plant's limits on, MuJoCo's
own joint limits (soft constraints) and actuator force ranges act, not ours; the base-actuator
lag is MuJoCo's first-order ``filter`` dynamics, integrated by its RK4 like our lag state. The
odometry drift is the closed form of our drift state, ``d(t) = r t + s (q(t) - q(0))`` (exact:
RK4 integrates ``d' = r + s dq`` with the same weights as ``q' = dq``).

The loop over the steps is Python by necessity (MuJoCo's step is the plant), one C call of the
controller and one ``mj_step`` per step: about 40 + 130 us per step on the 2-core machine, 1-2 s
for the paper's 6 s. MuJoCo is a dependency of symse3 (PyPI's ``mujoco``).
"""

from __future__ import annotations

import functools
import time

import numpy as np

from symse3 import codegen
from symse3.codegen import CFunction
from symse3.sim.step import controller_function, observation_function, parameter_layout

__all__ = ["model", "run"]


def _mujoco():
    try:
        import mujoco
    except ImportError as err:
        raise ValueError("plant='mujoco' needs MuJoCo, a dependency of symse3 that is not "
                         "importable here: python3 -m pip install mujoco") from err
    return mujoco


def model(robot, plant_limits, lag, dt):
    """The MuJoCo model of the robot for a run: :func:`symse3.robot.to_mjcf` with the plant's
    limits (None: none), the actuator lags and the time step."""
    from symse3.robot import to_mjcf

    mujoco = _mujoco()
    text = to_mjcf(robot, limits=plant_limits is not None and plant_limits.stops,
                   saturation=plant_limits is not None and plant_limits.saturation,
                   actuator_lag=lag, timestep=dt,
                   **({} if plant_limits is None else
                      {"stop_time_constant": plant_limits.time_constant}))
    return mujoco.MjModel.from_xml_string(text)


@functools.cache
def _compiled_controller(robot, controller, weighting, posture):
    f = controller_function(robot, controller, weighting, posture)
    return CFunction(codegen.build([f], f.name()).library, f)


def run(robot, controller, weighting, x0, refs, p, steps, plant_limits, compiled=True,
        posture="fixed"):
    """(X, Y, E, wall) of a run on MuJoCo, in the layouts of :func:`symse3.sim.run_function`
    (states, step outputs, observations); ``wall`` the seconds of the loop."""
    mujoco = _mujoco()
    n = robot.nq
    P = {k: p[s] for k, (s, _) in parameter_layout(n).items()}
    dt, lag = float(P["dt"][0]), P["lag"]
    m = model(robot, plant_limits, lag, dt)
    data = mujoco.MjData(m)
    lagged = np.flatnonzero(lag > 0)
    act_index = m.actuator_actadr[lagged]
    if compiled:
        ctrl = _compiled_controller(robot, controller, weighting, posture)
    else:  # CasADi's virtual machine; a one-output Function returns its DM, not a list
        f = controller_function(robot, controller, weighting, posture)

        def ctrl(*args):
            return [np.array(f(*args))]
    data.qpos[:], data.qvel[:] = x0[:n], x0[n:2 * n]
    data.act[act_index] = x0[2 * n + lagged]
    X = np.zeros((4 * n, steps + 1))
    Y = np.zeros((3 * n + 12, steps))
    X[:, 0] = x0
    q_init = x0[:n].copy()
    t0 = time.perf_counter()
    for k in range(steps):
        y = np.asarray(ctrl(X[:, k], refs[:, k], p)[0]).ravel()
        Y[:, k] = y
        data.ctrl[:] = y[:n]
        mujoco.mj_step(m, data)
        x = X[:, k + 1]
        x[:n], x[n:2 * n] = data.qpos, data.qvel
        x[2 * n:3 * n] = y[:n]  # ideal actuators record the command (symse3.sim.step._finish)
        x[2 * n + lagged] = data.act[act_index]
        x[3 * n:] = P["drift_rate"] * (k + 1) * dt + P["drift_scale"] * (x[:n] - q_init)
    wall = time.perf_counter() - t0
    E = np.array(observation_function(robot).map(steps + 1)(X, refs[:, :steps + 1], p))
    return X, Y, E, wall
