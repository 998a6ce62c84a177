"""Pinocchio's own reduced model of a URDF, built here independently of ``symse3.robot.tree``,
and the comparison of a ``Robot`` with it (fk, body Jacobian, M, bias, inverse and forward
dynamics at random states).

The reference follows the documented rules with Pinocchio's API only: the full model
(``mimic=True``: a mimic joint follows its master; where Pinocchio cannot build that, the
mimic tags are applied to the locked values here; ``JointModelComposite(PX, PY, RZ)`` as root
joint for a planar base), every joint off the tip's path (and every joint named in ``locked``)
locked at its given value or 0 clamped into its limits, ``pin.buildReducedModel``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

from symse3 import se3


def planar_base() -> pin.JointModelComposite:
    joint = pin.JointModelComposite()
    for sub in (pin.JointModelPX(), pin.JointModelPY(), pin.JointModelRZ()):
        joint.addJoint(sub)
    return joint


def _frame(model, name):
    ids = [i for i, f in enumerate(model.frames) if f.name == name]
    bodies = [i for i in ids if model.frames[i].type == pin.FrameType.BODY]
    return (bodies or ids)[0]


def reduced_model(xml: str, tip: str, locked=None, planar=False, placement=None,
                  base_inertia=None, gravity=(0.0, 0.0, -9.81), armature=None):
    """(reduced model, tip frame id): the reference of ``Robot.from_urdf`` on this URDF text."""
    locked = locked or {}
    build = ((lambda mimic: pin.buildModelFromXML(xml, planar_base(), "base", mimic=mimic))
             if planar else (lambda mimic: pin.buildModelFromXML(xml, mimic=mimic)))
    try:
        full, tags = build(True), {}
    except ValueError:  # Pinocchio needs each master before its mimic joints (not romeo.urdf)
        full, tags = build(False), _mimic_tags(xml)
    if placement is not None:
        full.jointPlacements[1] = placement
    if base_inertia is not None:
        full.appendBodyToJoint(1, base_inertia, pin.SE3.Identity())
    tip_joint = full.frames[_frame(full, tip)].parentJoint
    path = set(full.supports[tip_joint])
    lock = [i for i in range(1, full.njoints)
            if not (planar and i == 1) and (i not in path or full.names[i] in locked)]
    mimics = {int(m): int(s) for m, s in zip(full.mimicking_joints, full.mimicked_joints,
                                             strict=True)}
    lock += [m for m, s in mimics.items() if s in lock and m not in lock]
    q = pin.neutral(full)
    values = {}
    for i in sorted(lock, key=lambda i: full.names[i] in tags):  # masters before mimic joints
        j = full.joints[i]
        if j.nq == 0:  # a mimic joint: its value follows the master's in q
            continue
        lo, hi = full.lowerPositionLimit[j.idx_q], full.upperPositionLimit[j.idx_q]
        v = locked.get(full.names[i], 0.0 if j.nq != 1 else float(np.clip(0.0, lo, hi)))
        if full.names[i] in tags:
            master, k, o = tags[full.names[i]]
            v = k * values[master] + o
        values[full.names[i]] = v
        q[j.idx_q:j.idx_q + j.nq] = [np.cos(v), np.sin(v)] if j.nq == 2 else [v]
    reduced = pin.buildReducedModel(full, sorted(lock), q)
    reduced.gravity = pin.Motion(np.asarray(gravity, dtype=float), np.zeros(3))
    if armature is not None:
        reduced.armature = np.asarray(armature, dtype=float)
    return reduced, _frame(reduced, tip)


def _mimic_tags(xml: str) -> dict[str, tuple[str, float, float]]:
    """mimic joint -> (master, multiplier, offset), read from the URDF text."""
    out = {}
    for j in ET.fromstring(xml).iter("joint"):
        m = j.find("mimic")
        if m is not None and j.get("type") != "fixed":
            out[j.get("name")] = (m.get("joint"), float(m.get("multiplier", 1.0)),
                                  float(m.get("offset", 0.0)))
    return out


def configuration(model, q) -> np.ndarray:
    """Our coordinates (one per degree of freedom) as the model's configuration."""
    out, k = [], 0
    for j in list(model.joints)[1:]:
        for _ in range(j.nv):
            out.extend([np.cos(q[k]), np.sin(q[k])] if j.nq == 2 * j.nv else [q[k]])
            k += 1
    return np.array(out)


def _split(out, rows, cols, n):
    """A mapped output (rows x cols*n) as n matrices (rows x cols)."""
    return np.asarray(out).reshape(rows, cols, n, order="F").transpose(2, 0, 1)


def _rel(a, b) -> float:
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1.0))


def compare(robot, model, fid, n: int = 20, seed: int = 0) -> dict[str, float]:
    """Largest relative error (|ours - pin| / max(|pin|, 1), per state) over n random states
    (q within the limits), for fk, J, M, bias, inverse and forward dynamics."""
    assert robot.nq == model.nv, (robot.joint_names, list(model.names))
    rng = np.random.default_rng(seed)
    nq = robot.nq
    Q = robot.random_configurations(n, rng)
    dQ, ddQ, T = (rng.normal(0, 1, (n, nq)), rng.normal(0, 1, (n, nq)),
                  rng.normal(0, 2, (n, nq)))
    fns = {k: robot.function(k).map(n) for k in ("fk", "jacobian", "mass_matrix", "bias",
                                                 "inverse_dynamics", "forward_dynamics")}
    fk = _split(fns["fk"](Q.T), 4, 4, n)
    J = _split(fns["jacobian"](Q.T), 6, nq, n)
    M = _split(fns["mass_matrix"](Q.T), nq, nq, n)
    h = np.asarray(fns["bias"](Q.T, dQ.T)).T
    tau = np.asarray(fns["inverse_dynamics"](Q.T, dQ.T, ddQ.T)).T
    ddq = np.asarray(fns["forward_dynamics"](Q.T, dQ.T, T.T)).T
    data = model.createData()
    err = dict.fromkeys(("fk", "J", "M", "bias", "inverse_dynamics", "forward_dynamics"), 0.0)
    zero = np.zeros(nq)
    for k in range(n):
        pq = configuration(model, Q[k])
        pin.framesForwardKinematics(model, data, pq)
        ref = {"fk": data.oMf[fid].homogeneous,
               "J": se3.from_pin(pin.computeFrameJacobian(model, data, pq, fid, pin.LOCAL))
               .reshape(6, -1),
               "M": np.triu(pin.crba(model, data, pq)) + np.triu(data.M, 1).T,
               "bias": pin.rnea(model, data, pq, dQ[k], zero).copy(),
               "inverse_dynamics": pin.rnea(model, data, pq, dQ[k], ddQ[k]).copy(),
               "forward_dynamics": pin.aba(model, data, pq, dQ[k], T[k]).copy()}
        ours = {"fk": fk[k], "J": J[k], "M": M[k], "bias": h[k], "inverse_dynamics": tau[k],
                "forward_dynamics": ddq[k]}
        for key in err:
            err[key] = max(err[key], _rel(ours[key], ref[key]))
    return err
