"""Runs of any length in bounded memory: the generated closed loop in chunks of :data:`CHUNK` steps.

One generated run of CHUNK steps (:func:`symse3.sim.step.compiled_run`, a ``mapaccum`` of the
step) serves every duration: a run of K steps calls it ceil(K / CHUNK) times, carrying the
state from one call to the next. The reference table of each chunk is computed just before it
(``columns(k0, k1)``), and the last chunk is padded by repeating its last reference column: the
loop is causal, so the padded steps change nothing before them, and they are dropped. With
``every`` = k only every k-th state (and the last) is kept. Memory is that of the kept result
plus one chunk, the time is linear in K, and a new duration compiles nothing. The arithmetic is
the same step function's, state after state: in CasADi's virtual machine the states equal those
of one ``mapaccum`` over all K steps bit for bit; compiled, up to the compiler's rounding (gcc
contracts and vectorises a loop of another length differently: measured 2e-16 in the pose
errors of the paper run, 1e-14 rad in q after its 6000 steps with the joint controller), as
between two runs of different lengths before (``tests/test_sim.py``).
"""

from __future__ import annotations

import time

import numpy as np

from symse3._checks import all_finite
from symse3.sim.step import compiled_run, run_function

__all__ = ["CHUNK", "run", "recorded", "check_finite"]

#: Steps per generated run: its expression graph, library and work arrays are those of CHUNK
#: steps whatever the duration (the graph of a 200,000-step mapaccum took 8 GB to build).
CHUNK = 500


def check_finite(X, Y, E) -> None:
    """ValueError unless the states, step outputs and observations of a run are finite."""
    if not (all_finite(X) and all_finite(Y) and all_finite(E)):
        raise ValueError("simulate: the simulation diverged (non-finite state); reduce dt or "
                         "the gains")


def recorded(steps: int, every: int) -> np.ndarray:
    """The indices of the kept states of a K-step run: 0, k, 2k, ... and K."""
    idx = np.arange(0, steps + 1, every)
    return idx if idx[-1] == steps else np.r_[idx, steps]


def run(robot, controller: str, weighting: str, hold: str, posture: str, compiled: bool, x0,
        p, columns, steps: int, every: int = 1):
    """The closed loop over ``steps`` steps from state x0 with parameters p.

    ``columns(k0, k1)``: the reference table for the states k0..k1 (zoh: k1 - k0 + 1 columns;
    continuous hold: 2 (k1 - k0) + 1, at the half steps too). Returns ``(X, Y, E, R, wall)`` at
    the kept states :func:`recorded`: the states X (nx, r), the step outputs Y (ny, r') of the
    kept steps before the last state, the observations E (3, r), the reference columns R at the
    kept states, and the wall time of the generated calls (s). ValueError as soon as a state is
    not finite.
    """
    f = (compiled_run if compiled else run_function)(robot, controller, weighting, hold, CHUNK,
                                                     posture)
    width = CHUNK + 1 if hold == "zoh" else 2 * CHUNK + 1
    stride = 1 if hold == "zoh" else 2
    keep = recorded(steps, every)
    kept_steps = keep[keep < steps]
    out, wall, x = None, 0.0, np.asarray(x0, dtype=float)
    for k0 in range(0, steps, CHUNK):
        k1 = min(k0 + CHUNK, steps)
        table = columns(k0, k1)
        padded = np.hstack([table, np.repeat(table[:, -1:], width - table.shape[1], axis=1)])
        t0 = time.perf_counter()
        X, Y, E = f(x, padded, p)
        wall += time.perf_counter() - t0
        X, Y, E = np.asarray(X), np.asarray(Y), np.asarray(E)
        m = k1 - k0
        check_finite(X[:, :m + 1], Y[:, :m], E[:, :m + 1])
        if out is None:  # the kept result, allocated once: no copies of a long run
            out = [np.empty((a.shape[0], n)) for a, n in
                   ((X, len(keep)), (Y, len(kept_steps)), (E, len(keep)), (table, len(keep)))]
        # the kept states k0 < k <= k1 (k0 ended the previous chunk), the kept steps k0..k1 - 1
        states = slice(np.searchsorted(keep, k0, "right" if k0 else "left"),
                       np.searchsorted(keep, k1, "right"))
        outputs = slice(np.searchsorted(kept_steps, k0), np.searchsorted(kept_steps, k1))
        local, local_steps = keep[states] - k0, kept_steps[outputs] - k0
        out[0][:, states], out[2][:, states] = X[:, local], E[:, local]
        out[1][:, outputs] = Y[:, local_steps]
        out[3][:, states] = table[:, stride * local]
        x = X[:, m]
    return (*out, wall)
