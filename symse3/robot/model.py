"""``Robot``: a robot from a URDF, the chain to its tip, with symbolic kinematics and dynamics.

Pinocchio parses the URDF, reduces a tree to the chain from the root to the tip with the other
joints locked (``tree.py``) and supplies the constant parameters (``chain.py``); the algorithms
are ours, in CasADi SX (``algorithms.py``). Each quantity is one ``casadi.Function`` with named
inputs, built once per robot (``robot.function(name)``); the methods call it with CasADi symbols
(expression out) or with numbers (checked, numpy out).
"""

from __future__ import annotations

import dataclasses
import functools
import re
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin

from symse3._checks import all_finite, as_floats, first_nonfinite, is_symbolic
from symse3._dual import to_numpy
from symse3.robot import algorithms as alg
from symse3.robot import tree
from symse3.robot.chain import Chain, chain_from_pin, frame_placement

__all__ = ["Robot", "identifier"]

# name -> (input names, output name, builder(chain, *SX inputs))
_FUNCTIONS = {
    "fk": (("q",), "pose", alg.fk),
    "jacobian": (("q",), "J", alg.jacobian),
    "jacobian_dot_times_qdot": (("q", "dq"), "Jdot_dq", alg.jacobian_dot_times_qdot),
    "mass_matrix": (("q",), "M", alg.crba),
    "bias": (("q", "dq"), "h", lambda c, q, dq: alg.rnea(c, q, dq, ca.SX.zeros(c.n, 1))),
    "gravity": (("q",), "g",
                lambda c, q: alg.rnea(c, q, ca.SX.zeros(c.n, 1), ca.SX.zeros(c.n, 1))),
    "inverse_dynamics": (("q", "dq", "ddq"), "tau", alg.rnea),
    "forward_dynamics": (("q", "dq", "tau"), "ddq", alg.aba),
    "kinetic_energy": (("q", "dq"), "T", alg.kinetic_energy),
    "potential_energy": (("q",), "U", alg.potential_energy),
    "friction_torque": (("dq",), "tau_f", alg.friction_torque),
}


def identifier(text: str, default: str = "robot") -> str:
    """``text`` as a C identifier that CasADi accepts as a Function name: runs of other
    characters become one ``_``, no leading or trailing ``_``, ``robot_`` before a leading digit
    (``"2dof_planar"`` -> ``"robot_2dof_planar"``, ``"my--arm"`` -> ``"my_arm"``)."""
    out = re.sub(r"[^0-9A-Za-z]+", "_", str(text)).strip("_") or default
    return f"{default}_{out}" if out[0].isdigit() else out


def _gravity(gravity) -> np.ndarray:
    g = np.asarray(gravity, dtype=float).reshape(-1)
    if g.shape != (3,) or not np.all(np.isfinite(g)):
        raise ValueError(f"gravity: expected a finite 3-vector, got {gravity!r}")
    return g


def _armature(armature, names, locked) -> np.ndarray | None:
    """The armature per free joint, from a sequence (free-joint order) or a dict name -> value
    (missing: 0; locked joints' entries do not matter)."""
    if not isinstance(armature, dict):
        return armature
    unknown = [k for k in armature if k not in names and k not in locked]
    if unknown:
        raise ValueError(f"armature: {', '.join(map(repr, unknown))} not a joint of the model; "
                         f"its joints are {', '.join(names)}")
    return [armature.get(name, 0.0) for name in names]

_MATRICES = ("fk", "jacobian", "mass_matrix")


@functools.lru_cache(maxsize=64)
def _mapped(f: ca.Function, n: int) -> ca.Function:
    """``f.map(n)``, kept for the batch sizes used most recently."""
    return f.map(n)


def _item_shape(name: str, f: ca.Function) -> tuple:
    """The numpy shape of one item's result: a matrix, a vector, or a float."""
    rows, width = f.size_out(0)
    if name in _MATRICES:
        return (rows, width)
    return (rows,) if rows > 1 else ()


class Robot:
    """A robot's chain to its tip: joint data, limits, and symbolic kinematics and dynamics.

    Build it with :meth:`from_urdf` (or :func:`symse3.robot.mobile_manipulator`). Joint
    coordinates are one number per free joint (angle or displacement, also for continuous
    joints); ``nq`` is their count, ``joint_names`` their names in order, ``locked`` the URDF's
    joints held fixed (name -> value). Twists are body twists in (omega, v) order
    (docs/conventions.md).

    >>> from symse3.robot import mobile_manipulator
    >>> robot = mobile_manipulator()
    >>> robot.nq, robot.joint_names[:3]
    (9, ('base_x', 'base_y', 'base_yaw'))
    >>> robot.fk(np.zeros(9))[:3, 3].round(4)
    array([ 0.4521, -0.15  ,  1.7036])
    """

    def __init__(self, chain: Chain, pin_model: pin.Model, tip_frame: str, locked=None):
        self.chain = chain
        self.pin_model = pin_model
        self.tip_frame = tip_frame
        self.pin_frame_id = tree.frame_id(pin_model, tip_frame)
        self.name = chain.name
        self.nq = chain.n
        self.joint_names = tuple(j.name for j in chain.joints)
        self.locked = dict(locked or {})
        self.lower = np.array([j.lower for j in chain.joints])
        self.upper = np.array([j.upper for j in chain.joints])
        self.velocity_limit = np.array([j.velocity_limit for j in chain.joints])
        self.effort_limit = np.array([j.effort_limit for j in chain.joints])
        self.armature = np.array([j.armature for j in chain.joints])
        self.damping = np.array([j.damping for j in chain.joints])
        self.friction = np.array([j.friction for j in chain.joints])
        #: whether the simulator's controllers cancel :meth:`friction_torque` (with_friction)
        self.friction_compensated = False
        #: the URDF file the robot was read from (its geometry draws the 3D replays), or None
        self.source = None
        self.gravity_vector = chain.gravity.copy()
        self._functions: dict[str, ca.Function] = {}
        self._frame_functions: dict[str, ca.Function] = {}

    @classmethod
    def from_urdf(cls, path, tip_frame: str, *, locked=None, base=None, base_inertia=None,
                  armature=None, gravity=(0.0, 0.0, -9.81), friction: bool = False) -> Robot:
        """Load a robot from a URDF file through Pinocchio: the chain from the root to
        ``tip_frame``, every other joint locked (docs/robot.md).

        The model is the kinematic path from the URDF's root to the tip (the paper's chain,
        Section 5); every moving joint off that path is locked, its subtree's inertia carried
        by the link it hangs from (Pinocchio's ``buildReducedModel`` of the full URDF). A mimic
        joint follows its master (locked with it); one whose master is free is refused.
        Supported joints: revolute, continuous, prismatic (any axis) and fixed (merged into
        their parent link).

        Parameters
        ----------
        path : str or Path
            The URDF file.
        tip_frame : str
            The end-effector frame: a link, or a fixed or moving joint, of the URDF.
        locked : dict, optional
            Joint name -> value for the joints off the path (default: their neutral value, 0
            clamped into their limits); naming a joint of the path locks it too.
        base : {None, "planar"}
            ``"planar"`` adds the holonomic base of the paper's Nomad XR4000 (Section 5) under
            the URDF's root: ``base_x``, ``base_y`` (prismatic), ``base_yaw`` (revolute about
            z), unbounded, before the URDF's joints; its body is the URDF's root link with
            everything fixed or locked to it. A URDF ``planar`` root joint is read as the same
            three joints; a ``floating`` joint is refused (not in scope).
        base_inertia : tuple, optional
            (mass, com (3), 3x3 inertia about the com) added to the base body, in the root
            link's frame.
        armature : sequence or dict, optional
            The reflected motor inertia per free joint, in ``joint_names`` order or name ->
            value (default: zeros).
        gravity : (3,) array
            The world-frame gravity vector.
        friction : bool
            Keep the joints' ``<dynamics damping friction>`` (the simulator's plant and
            ``to_mjcf`` then include them); by default they are set to zero, as before, since
            the controllers here do not compensate friction unless asked
            (:meth:`with_friction` sets them on any robot).

        Returns
        -------
        Robot

        Raises
        ------
        ValueError
            Naming the reason and the way out: a missing file, a closed loop, an unsupported
            joint, an unknown frame or joint name, a locked value outside the limits, a chain
            with no free joint, bad gravity or armature.

        Examples
        --------
        >>> from symse3.robot import URDF_PATH
        >>> robot = Robot.from_urdf(URDF_PATH, "ee")
        >>> robot.nq, robot.joint_names[:3], robot.fk(robot.random_configurations(1, 0)[0]).shape
        (9, ('base_x', 'base_y', 'base_yaw'), (4, 4))
        """
        g = _gravity(gravity)
        reduction = tree.reduce(path, tip_frame, locked, base, base_inertia)
        return cls._from_reduction(reduction, Path(path), tip_frame, g, armature, friction)

    @classmethod
    def from_mjcf(cls, path, tip_frame: str, *, locked=None, base=None, base_inertia=None,
                  armature=None, gravity=None, friction: bool = False) -> Robot:
        """Load a robot from an MJCF file (MuJoCo's format; MuJoCo Menagerie, robosuite, ...)
        through MuJoCo and Pinocchio: the chain from the root to ``tip_frame``, every other
        joint locked, as :meth:`from_urdf` (docs/robot.md).

        MuJoCo compiles the file (includes, defaults, ``<compiler>``) and the robot is built
        from its compiled model: kinematics, inertias, the enforced limits, the joint
        equalities (mimic joints), ``armature``, ``damping``, ``frictionloss``, the actuators'
        force limits and the gravity. A joint coordinate is MuJoCo's ``qpos`` of the joint; a
        scene's other bodies are locked off the path.

        Parameters
        ----------
        path : str or Path
            The MJCF file, or a MuJoCo Menagerie robot folder (``universal_robots_ur5e/``: its
            one robot file, not ``scene.xml``).
        tip_frame : str
            The end-effector frame: a body or a site of the file.
        locked, base, base_inertia, friction
            As for :meth:`from_urdf`; ``friction=True`` keeps the file's ``damping`` and
            ``frictionloss`` (the plant and ``to_mjcf`` then include them).
        armature : sequence or dict, optional
            The reflected motor inertia per free joint (default: the file's ``armature``).
        gravity : (3,) array, optional
            The world-frame gravity vector (default: the file's ``<option gravity>``).

        Returns
        -------
        Robot

        Raises
        ------
        ValueError
            A missing file, a file MuJoCo does not compile, a free or ball joint on the path to
            the tip, a nonlinear joint equality, an unknown frame or joint name, and the errors
            of :meth:`from_urdf`.

        Examples
        --------
        >>> import tempfile, pathlib
        >>> xml = '''<mujoco><worldbody><body name="link"><joint name="hinge" axis="0 1 0"
        ...   damping="0.5"/><geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.03"
        ...   mass="1"/><site name="tip" pos="0.4 0 0"/></body></worldbody></mujoco>'''
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "arm.xml"
        >>> _ = path.write_text(xml)
        >>> robot = Robot.from_mjcf(path, "tip", friction=True)
        >>> robot.joint_names, robot.damping, robot.fk([0.0])[:3, 3].round(3) + 0.0
        (('hinge',), array([0.5]), array([0.4, 0. , 0. ]))
        """
        g = None if gravity is None else _gravity(gravity)
        reduction = tree.reduce(path, tip_frame, locked, base, base_inertia, mjcf=True)
        if g is None:
            g = np.asarray(reduction.model.gravity.linear, dtype=float).copy()
        source = tree.mjcf_tree.robot_file(path)
        return cls._from_reduction(reduction, source, tip_frame, g, armature, friction)

    @classmethod
    def _from_reduction(cls, reduction, source: Path, tip_frame, g, armature, friction):
        """The Robot of a reduced model: gravity, armature (None: the model's) and friction
        (False: zeroed) set in the chain and the Pinocchio model alike."""
        model = reduction.model
        model.gravity = pin.Motion(g, np.zeros(3))
        name = identifier(model.name or source.stem)
        chain = chain_from_pin(model, tip_frame, name=name)
        if armature is not None:
            names = [j.name for j in chain.joints]
            chain = chain.with_armature(_armature(armature, names, reduction.locked))
        model.armature = np.array([j.armature for j in chain.joints])
        if not friction:        # the file's damping and friction only on request
            chain = chain.with_friction(np.zeros(chain.n), np.zeros(chain.n))
            model.damping, model.friction = np.zeros(model.nv), np.zeros(model.nv)
        robot = cls(chain, model, tip_frame, reduction.locked)
        robot.source = source
        return robot

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, nq={self.nq}, tip={self.tip_frame!r})"

    # --- casadi.Function objects --------------------------------------------------------------

    def function(self, name: str) -> ca.Function:
        """The ``casadi.Function`` of one quantity, built once: ``fk``, ``jacobian``,
        ``jacobian_dot_times_qdot``, ``mass_matrix``, ``bias``, ``gravity``,
        ``inverse_dynamics``, ``forward_dynamics``, ``kinetic_energy``, ``potential_energy``.

        Inputs are named ``q``, ``dq``, ``ddq``, ``tau`` (column vectors of length nq); the
        Function is named ``<robot name>_<name>`` (a C identifier, for code generation).
        """
        if name not in _FUNCTIONS:
            raise ValueError(f"unknown function {name!r}; available: {', '.join(_FUNCTIONS)}")
        if name not in self._functions:
            inputs, output, builder = _FUNCTIONS[name]
            syms = [ca.SX.sym(s, self.nq) for s in inputs]
            expr = ca.cse(ca.SX(builder(self.chain, *syms)))  # shared subexpressions once
            self._functions[name] = ca.Function(f"{self.name}_{name}", syms, [expr],
                                                list(inputs), [output])
        return self._functions[name]

    @property
    def functions(self) -> dict[str, ca.Function]:
        """All the Functions of :meth:`function`, by name."""
        return {name: self.function(name) for name in _FUNCTIONS}

    def _call(self, name: str, *args):
        inputs = _FUNCTIONS[name][0]
        f = self.function(name)
        if is_symbolic(*args):
            checked = [self._check_symbolic(a, n) for a, n in zip(args, inputs, strict=True)]
            return f(*checked)
        return self._evaluate(name, f, [self._check_batch(a, n) for a, n in zip(args, inputs,
                                                                                 strict=True)])

    def _evaluate(self, name: str, f: ca.Function, items):
        """f on checked numeric arguments ``(array, leading shape or None)``: one call for a
        single value, one call of ``f.map(n)`` (CasADi's virtual machine, the same code per
        item, so bit for bit the single calls) for a batch of n, leading shapes broadcast."""
        leads = [lead for _, lead in items if lead is not None]
        if not leads:
            out = f(*[a.reshape(self.nq) for a, _ in items])
            # matrices keep their shape (a 6 x 1 Jacobian of one joint); vectors are flat
            out = np.array(out, dtype=float) if name in _MATRICES else to_numpy(out)
        else:
            shape = np.broadcast_shapes(*leads)
            n = int(np.prod(shape))
            if n == 0:  # an empty batch: an empty result of the right shape
                return np.zeros((*shape, *_item_shape(name, f)))
            cols = [np.broadcast_to(a if lead is not None else a.reshape(self.nq),
                                    (*shape, self.nq)).reshape(n, self.nq).T for a, lead in items]
            res = np.array(_mapped(f, n)(*cols), dtype=float)  # (rows, n * cols), side by side
            rows, width = f.size_out(0)
            out = res.reshape(rows, n, width).transpose(1, 0, 2)
            if name not in _MATRICES:
                out = out[:, :, 0] if rows > 1 else out[:, 0, 0]
            out = out.reshape(*shape, *out.shape[1:])
        if not np.all(np.isfinite(out)):
            raise ValueError(f"{name}: the result is not finite (singular articulated inertia?)")
        return out

    def _check_batch(self, x, name):
        """``(array, leading shape)`` of joint vectors: (nq,) or (nq, 1) is one (None), and
        (..., nq) a batch with that leading shape. ValueError for other shapes or non-finite
        numbers."""
        a = as_floats(x, name, f"{self.nq} numbers")
        if a.shape in ((self.nq,), (self.nq, 1)):
            lead = None
        elif a.ndim >= 2 and a.shape[-1] == self.nq:
            lead = a.shape[:-1]
        else:
            raise ValueError(f"{name}: expected a vector of {self.nq} joint values (or an array "
                             f"(..., {self.nq}) of them), got shape {a.shape}")
        if not all_finite(a):
            bad = first_nonfinite(a.reshape(-1, self.nq))
            raise ValueError(f"{name}: expected finite numbers, got "
                             f"{a.reshape(-1, self.nq)[bad].tolist()}"
                             + (f" at row {bad} of the batch" if lead else ""))
        return a, lead

    def _check_symbolic(self, x, name):
        if not isinstance(x, (ca.SX, ca.MX)):
            return self._check_numeric(x, name)
        if x.shape == (1, self.nq):
            x = x.T
        if x.shape != (self.nq, 1):
            raise ValueError(f"{name}: expected a vector of {self.nq} joint values, got a CasADi "
                             f"expression of shape {x.shape}")
        return x

    def _check_numeric(self, x, name):
        a = as_floats(x, name, f"{self.nq} numbers")
        if a.shape not in ((self.nq,), (self.nq, 1), (1, self.nq)):
            raise ValueError(f"{name}: expected a vector of {self.nq} joint values, got shape "
                             f"{a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name}: expected finite numbers, got {a.ravel().tolist()}")
        return a.reshape(self.nq)

    # --- kinematics ---------------------------------------------------------------------------

    def fk(self, q):
        """The 4x4 world pose ``g = rho(q)`` of the tip frame: the forward kinematics map (23)."""
        return self._call("fk", q)

    def jacobian(self, q):
        """The 6 x nq body Jacobian, rows (omega, v): ``g^-1 gdot = J(q) qdot`` (Section 4.2; the
        J of eqs. 20, 21 and 26)."""
        return self._call("jacobian", q)

    def jacobian_dot_times_qdot(self, q, dq):
        """``d/dt(J(q)) qdot`` (body, (omega, v)): the tip's ``d/dt(g^-1 gdot)`` at zero ddq, the
        drift term of the workspace acceleration ``Xdot = J ddq + Jdot qdot`` (Section 6.3,
        pulling the reference acceleration of eq. 18 back to joint space)."""
        return self._call("jacobian_dot_times_qdot", q, dq)

    def frame_pose(self, q, frame: str):
        """The 4x4 world pose of any frame of the model (a link, joint or fixed frame of the
        URDF, e.g. ``"puma_dh3"``): the forward kinematics (23) to that frame.
        ``frame_function(frame)`` is its casadi.Function."""
        f = self.frame_function(frame)
        if is_symbolic(q):
            return f(self._check_symbolic(q, "q"))
        return self._evaluate("fk", f, [self._check_batch(q, "q")])

    def frame_function(self, frame: str) -> ca.Function:
        """The ``casadi.Function`` q -> 4x4 pose of a frame of the model, built once."""
        if frame not in self._frame_functions:
            tip_joint, placement = frame_placement(self.chain, self.pin_model, frame)
            chain = dataclasses.replace(self.chain, tip_joint=tip_joint, tip_placement=placement)
            q = ca.SX.sym("q", self.nq)
            ident = identifier(frame, "frame")
            self._frame_functions[frame] = ca.Function(
                f"{self.name}_fk_{ident}", [q], [ca.cse(ca.SX(alg.fk(chain, q)))], ["q"],
                ["pose"])
        return self._frame_functions[frame]

    # --- dynamics -----------------------------------------------------------------------------

    def mass_matrix(self, q):
        """The joint-space inertia ``M(q)`` of eq. (22), armature included (composite-rigid-body
        algorithm)."""
        return self._call("mass_matrix", q)

    def bias(self, q, dq):
        """``C(q, dq) dq + g(q)``: the Christoffel term ``Gamma dq dq`` of eq. (22) plus gravity."""
        return self._call("bias", q, dq)

    def gravity(self, q):
        """The gravity torques ``g(q)`` of eq. (22) (``= dU/dq``, U the potential energy)."""
        return self._call("gravity", q)

    def inverse_dynamics(self, q, dq, ddq):
        """``tau = M(q) ddq + C(q, dq) dq + g(q)`` (eq. 22 with gravity) by recursive
        Newton-Euler."""
        return self._call("inverse_dynamics", q, dq, ddq)

    def forward_dynamics(self, q, dq, tau):
        """``ddq = M(q)^-1 (tau - C(q, dq) dq - g(q))`` (eq. 22 solved for ddq) by Featherstone's
        articulated-body algorithm."""
        return self._call("forward_dynamics", q, dq, tau)

    def friction_torque(self, dq):
        """The joint friction ``-damping dq - friction tanh(dq / FRICTION_SPEED)``
        (:func:`symse3.robot.algorithms.friction_torque`; zero unless the URDF or
        :meth:`with_friction` gives damping or friction). The simulator adds it to the applied
        torque; the dynamics of eq. (22) exclude it, as Pinocchio's do."""
        return self._call("friction_torque", dq)

    @property
    def has_friction(self) -> bool:
        """Whether any joint has damping or Coulomb friction."""
        return bool(np.any(self.damping) or np.any(self.friction))

    def with_friction(self, damping=None, friction=None, compensated: bool | None = None
                      ) -> Robot:
        """This robot with the viscous damping (N m s/rad, N s/m) and Coulomb friction
        (N m, N) per joint given (sequences in ``joint_names`` order; None keeps the current
        ones). ``compensated``: the simulator's controllers add ``-friction_torque(dq)`` (the
        model's friction at the measured rates) to their torque before its saturation (None
        keeps the current choice; a new robot's is False). The other functions are shared; the
        generated code of a frictionless robot is unchanged."""
        chain = self.chain.with_friction(self.damping if damping is None else damping,
                                         self.friction if friction is None else friction)
        model = self.pin_model.copy()
        model.damping = np.array([j.damping for j in chain.joints])
        model.friction = np.array([j.friction for j in chain.joints])
        robot = type(self)(chain, model, self.tip_frame, self.locked)
        robot._functions = {k: f for k, f in self._functions.items() if k != "friction_torque"}
        robot.friction_compensated = bool(self.friction_compensated if compensated is None
                                          else compensated)
        robot.source = self.source
        return robot

    def kinetic_energy(self, q, dq):
        """``dq^T M(q) dq / 2``, summed over the bodies and the armature."""
        return self._call("kinetic_energy", q, dq)

    def potential_energy(self, q):
        """The gravitational potential energy ``-sum_i m_i g . c_i(q)``."""
        return self._call("potential_energy", q)

    # --- helpers ------------------------------------------------------------------------------

    def pin_configuration(self, q) -> np.ndarray:
        """Our joint vector as Pinocchio's configuration (continuous joints become cos, sin)."""
        q = self._check_numeric(q, "q")
        out = []
        for qi, j in zip(q, self.chain.joints, strict=True):
            out.extend([np.cos(qi), np.sin(qi)] if j.continuous else [qi])
        return np.array(out)

    def random_configurations(self, n: int, rng=None, margin: float = 0.0) -> np.ndarray:
        """``n`` joint vectors (n x nq) uniform within the limits shrunk by ``margin`` (fraction
        of the range); unbounded joints are drawn in [-pi, pi]."""
        rng = np.random.default_rng(rng)
        lo = np.where(np.isfinite(self.lower), self.lower, -np.pi)
        hi = np.where(np.isfinite(self.upper), self.upper, np.pi)
        pad = margin * (hi - lo)
        return rng.uniform(lo + pad, hi - pad, size=(n, self.nq))
