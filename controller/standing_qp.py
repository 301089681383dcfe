"""The standing controller: the whole-body QP of :mod:`controller.formulation`, configured to stand.

Two sole contacts, the floating-base dynamics and torque limits, and four tasks (CoM with
capture-point feedback, torso orientation, joint posture, wrench regularisation) weighted by
:class:`~controller.gains.StandingGains`; torques are read from the actuated rows after the solve.
"""

from __future__ import annotations

import hashlib
import time

import numpy as np
import pinocchio as pin

from controller.constraints import ActuationLimits, FloatingBaseDynamics
from controller.contacts import SoleContact
from controller.formulation import Formulation
from controller.gains import StandingGains
from controller.interface import ControlOutput
from controller.qp_solvers import QPBackend, make_backend
from controller.tasks import ComTask, JointPositionLimits, OrientationTask, PostureTask, Task, WrenchRegularisation
from controller.tasks.frame_task import FrameTask
from models.support_polygon import Edge, hull_vertices, polygon_edges
from robots.errors import InvalidConfigError
from robots.pinocchio_model import build_pinocchio_model
from robots.spec import RobotSpec, SoleSpec

__all__ = ["ControlOutput", "StandingQP", "sole_contact"]

_RECENT_PART_SETS = 16  # part sets found by identity before their pattern is worked out again


def sole_contact(model: pin.Model, sole: SoleSpec, gains: StandingGains) -> SoleContact:
    """The 6D contact of ``sole`` under ``gains``' contact model, named after the sole frame."""
    return SoleContact(
        sole.frame,
        model.getFrameId(sole.frame),
        sole.length_m,
        sole.width_m,
        gains.friction,
        gains.cop_margin,
        gains.min_normal_force_n,
        gains.foot_kd,
        gains.torsion_limit,
        gains.contact_wrench_cone,
    )


class StandingQP:
    """Standing controller for one robot; call :meth:`reset` then :meth:`compute` each tick.

    ``solver``: ``osqp`` (workspace kept across ticks) or a qpsolvers backend name, see
    :func:`controller.qp_solvers.make_backend`. Contacts can be removed and added by name
    (:meth:`remove_contact`, :meth:`add_contact`); the solver workspace is then set up again for
    the new problem size, once, on the next tick.
    """

    def __init__(self, spec: RobotSpec, gains: StandingGains, solver: str = "osqp") -> None:
        if not isinstance(spec, RobotSpec):
            raise InvalidConfigError(f"spec must be a RobotSpec (load_spec), got {type(spec).__name__}", "spec")
        if not isinstance(gains, StandingGains):
            raise InvalidConfigError(f"gains must be StandingGains (gains_for), got {type(gains).__name__}", "gains")
        for sole in spec.soles:  # a margin past half a sole inverts the support box (the robot fell)
            if not 2 * gains.zmp_margin_m < min(sole.length_m, sole.width_m):
                raise InvalidConfigError(
                    f"zmp_margin_m {gains.zmp_margin_m:g} m leaves nothing of {spec.name}'s sole {sole.frame} "
                    f"({sole.length_m:g} x {sole.width_m:g} m)",
                    "zmp_margin_m",
                )
        self.spec = spec
        self._gains = gains
        self.model = build_pinocchio_model(spec)
        self.data = self.model.createData()
        model, g = self.model, gains
        self.nv = model.nv
        self.nj = model.nv - 6
        self.tau_max = np.array(model.effortLimit[6:])
        self.soles = {sole.frame: sole for sole in spec.soles}
        self.com_task = ComTask(g.com_weight, g.dcm_gain, g.com_height_kp, g.com_height_kd, g.cmp_margin_m)
        self.torso_task = OrientationTask(model.getFrameId(spec.torso_link), g.torso_weight, g.torso_kp, g.torso_kd)
        self.posture_task = PostureTask(g.posture_weight, g.posture_kp, g.posture_kd, model.nq)
        self.actuation = ActuationLimits(self.tau_max)
        tasks: list[Task] = [self.com_task, self.torso_task, self.posture_task, WrenchRegularisation(g.force_weight)]
        if g.joint_limits:
            tasks.append(
                JointPositionLimits(model, g.joint_limit_weight, 1.0 / g.rate_hz, g.joint_limit_braking_radps2)
            )
        self.formulation = Formulation(
            model,
            constraints=(FloatingBaseDynamics(), self.actuation),
            contacts=[sole_contact(model, sole, g) for sole in spec.soles],
            tasks=tasks,
            data=self.data,
        )
        # One solver workspace per problem structure, kept: a stepping controller that returns to
        # a configuration (double support, left or right stance) reuses its workspace. Keyed by
        # the parts' names and the sparsity pattern (a task replaced by another of the same name
        # on another frame has another pattern: solved on the old one, its rows were missed), and
        # found first by the parts themselves (a recent set's ids, the parts held so ids are not
        # reused; bounded): a switch back to parts seen needs no pattern worked out.
        self._backends: dict[tuple[object, ...], QPBackend] = {}
        self._recent: dict[tuple[int, ...], tuple[QPBackend, tuple[object, ...]]] = {}
        self.solver = solver  # builds the first workspace
        self.q_ref = np.zeros(model.nq)
        # The soles in the spec's order, and the task that holds each while it is released.
        self._sole_contacts = {c.name: c for c in self.formulation.contacts}
        self._hold_tasks = {
            name: FrameTask(c.frame_id, g.sole_hold_weight, g.sole_hold_kp, g.sole_hold_kd, name=f"hold {name}")
            for name, c in self._sole_contacts.items()
        }
        self.released: list[str] = []  # the soles released, in the order they were
        self._clearance_data = model.createData()  # sole_clearance_m's kinematics, apart from the QP's
        # The support polygon's edges (the active soles' hull, each sole shrunk by the ZMP margin),
        # set with the support box by reset and set_support.
        self.support_edges: list[Edge] = []

    @property
    def gains(self) -> StandingGains:
        """The gains the controller was built with, read-only: the tasks, contacts and the
        joint-limit period took theirs at construction, so a new set assigned here was half
        applied (the rate and the ZMP margin read live, the rest not; a margin the constructor
        refuses got through). Build another controller for other gains."""
        return self._gains

    # -- the problem and its solver ---------------------------------------------------------
    @property
    def solver(self) -> str:
        """The QP backend's name; setting it drops every kept workspace and sets the current one up."""
        return self._solver

    @solver.setter
    def solver(self, name: str) -> None:
        if not isinstance(name, str):
            raise InvalidConfigError(f"solver must be a solver's name (osqp, daqp, ...), got {name!r}", "solver")
        previous = getattr(self, "_solver", None)
        self._solver = name
        self._backends.clear()
        self._recent.clear()
        try:
            self._build_backend()
        except InvalidConfigError:
            if previous is not None:  # an unknown name leaves the controller as it was
                self._solver = previous
                self._build_backend()
            raise

    def _build_backend(self) -> None:
        f = self.formulation
        parts: tuple[SoleContact | Task, ...] = (*f.contacts, *f.tasks)
        ids = tuple(id(part) for part in parts)
        recent = self._recent.get(ids)
        if recent is None:
            h_pattern, a_pattern = f.sparsity()
            key = (
                tuple(part.name for part in parts),
                f.n,
                f.m,
                hashlib.sha256(np.packbits(a_pattern).tobytes() + np.packbits(f.equality).tobytes()).digest(),
            )
            backend = self._backends.get(key)
            if backend is None:
                backend = make_backend(self._solver, f.n, f.m, f.equality, h_pattern, a_pattern)
                self._backends[key] = backend
            if len(self._recent) >= _RECENT_PART_SETS:  # fresh parts made per switch: no growth
                del self._recent[next(iter(self._recent))]
            recent = (backend, parts)
            self._recent[ids] = recent
        self.backend: QPBackend = recent[0]
        self._backend_revision = f.revision

    def prepare(self) -> None:
        """Set the solver workspace of the current contacts and tasks up now (it is otherwise
        made on the next tick): a fallback warms the configurations it will switch to."""
        if self._backend_revision != self.formulation.revision:
            self._build_backend()

    @property
    def n(self) -> int:
        """Number of QP variables."""
        return self.formulation.n

    @property
    def m(self) -> int:
        """Number of QP constraint rows."""
        return self.formulation.m

    @property
    def equality_rows(self) -> np.ndarray:
        return self.formulation.equality

    def sparsity_patterns(self) -> tuple[np.ndarray, np.ndarray]:
        """Structural non-zeros of H and A (see :meth:`Formulation.sparsity`)."""
        return self.formulation.sparsity()

    def remove_contact(self, name: str) -> SoleContact:
        """Stop holding sole ``name`` (a sole frame name); returns the contact for :meth:`add_contact`.
        The last sole is kept: the standing QP's support polygon and CoM task need one."""
        self._check_not_last(name)
        return self.formulation.remove_contact(name)

    def _check_not_last(self, name: str) -> None:
        contacts = self.formulation.contacts
        if len(contacts) == 1 and contacts[0].name == name:
            raise InvalidConfigError(f"{name!r} is the last sole in contact: the standing QP needs one", "contact")

    def release_sole(self, name: str, q: np.ndarray) -> None:
        """Take sole ``name`` out of the contacts and put its foot back down where it was: a frame
        task (:attr:`StandingGains.sole_hold_weight` and gains) to the point below its position
        at configuration ``q`` at the height of the other sole's lowest corner, level, at its
        heading. For a sole the robot has
        lifted: held as a contact, the QP puts on it a force the ground does not give, and the
        torques meant to bear it swing the leg (seen: a Talos foot flung 0.86 m up in 0.3 s after
        an arm push unloaded it). The support (the CoM reference, the ZMP's box) stays the two
        soles': a standing robot rocked onto one foot is brought back onto both. The last sole is
        kept."""
        if name in self.released:
            raise InvalidConfigError(f"sole {name!r} is already released", "sole")
        lowest = self._lowest_corners_z(name, q)  # checks the name and q
        # The ground is where the other sole stands in q, as sole_clearance_m reads it (not the
        # support's height at the last reset: an estimated base drifts, and the foot held over
        # the ground by the drift would never land).
        ground_z = min(z for sole, z in lowest.items() if sole != name)
        task = self._hold_tasks[name]
        if any(t.name == task.name for t in self.formulation.tasks):
            raise InvalidConfigError(f"a task named {task.name!r} is already in the formulation", "task")
        self._check_not_last(name)
        self.formulation.contact(name)  # refused by name: no active contact
        placement = self._clearance_data.oMf[self._sole_contacts[name].frame_id]  # at q, just worked out
        yaw = float(np.arctan2(placement.rotation[1, 0], placement.rotation[0, 0]))
        task.position_ref = np.array([*placement.translation[:2], ground_z])
        c, s = np.cos(yaw), np.sin(yaw)
        task.rotation_ref = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        task.velocity_ref = np.zeros(3)
        task.acceleration_ref = np.zeros(3)
        self.formulation.change(remove=(name,), add=(task,))  # one rebuild
        self.released.append(name)

    def restore_sole(self, name: str, q: np.ndarray) -> None:
        """Hold released sole ``name`` as a contact again (the contacts in the spec's order) and
        take the support from both soles at configuration ``q``."""
        if name not in self.released:
            raise InvalidConfigError(f"sole {name!r} is not released", "sole")
        q = self._measured(q)
        self._restore(name)
        self.set_support(q)

    def _restore(self, name: str) -> None:
        hold = self._hold_tasks[name].name
        if not any(t.name == hold for t in self.formulation.tasks):
            raise InvalidConfigError(f"no active task {hold!r}", "task")
        self.released.remove(name)
        self._contacts_in_spec_order(remove=(hold,))

    def _contacts_in_spec_order(self, remove: tuple[str, ...] = ()) -> None:
        """The soles not released as contacts, in the spec's order: the workspace of before a
        release, not one of another column order; ``remove``: tasks dropped in the same rebuild
        (one for the lot: a restore took four)."""
        f = self.formulation
        soles = [contact for sole, contact in self._sole_contacts.items() if sole not in self.released]
        f.change(remove=(*remove, *(c.name for c in f.contacts)), add=soles)

    def sole_clearance_m(self, name: str, q: np.ndarray) -> float:
        """How far [m] the lowest corner of sole ``name`` is above the lowest corner of the other
        soles at configuration ``q``: 0 for soles flat on one floor, and read off the soles
        alone (a drift of the estimated base height does not move it)."""
        lowest = self._lowest_corners_z(name, q)
        return lowest[name] - min(z for sole, z in lowest.items() if sole != name)

    def lowest_corner_z(self, name: str, q: np.ndarray) -> float:
        """Height [m] of sole ``name``'s lowest corner at configuration ``q``: the floor under a
        loaded sole, flat or rocking on an edge (its frame's origin rises as it tilts)."""
        return self._lowest_corners_z(name, q)[name]

    def _lowest_corners_z(self, name: str, q: np.ndarray) -> dict[str, float]:
        """Each sole's lowest corner's height [m] at configuration ``q`` (``name`` checked)."""
        if name not in self._sole_contacts:
            raise InvalidConfigError(f"no sole {name!r}; soles: {', '.join(self._sole_contacts)}", "sole")
        model, data = self.model, self._clearance_data
        pin.forwardKinematics(model, data, self._measured(q))
        lowest = {}
        for sole, contact in self._sole_contacts.items():
            placement = pin.updateFramePlacement(model, data, contact.frame_id)
            corners = [placement.rotation[2, :2] @ (x, y) for x, y in self.soles[sole].corners_local(0.0)]
            lowest[sole] = float(placement.translation[2]) + min(corners)
        return lowest

    def warm_up_releases(self) -> None:
        """Set up the solver workspace of each single-support configuration now (one sole
        released), so that the tick that releases a sole does not pay for its setup (it still
        starts that workspace: about 1 ms on Talos with OSQP against 2.5-2.9 without)."""
        if self.released or len(self.formulation.contacts) != len(self._sole_contacts):
            raise InvalidConfigError("warm up with every sole in contact", "sole")
        f = self.formulation
        for name, task in self._hold_tasks.items():
            f.change(remove=(name,), add=(task,))
            self.prepare()
            self._contacts_in_spec_order(remove=(task.name,))
        self.prepare()

    def set_weight(self, task: str, weight: float) -> None:
        """Change task ``task``'s weight, in the task and in the Hessian (see
        :meth:`~controller.formulation.Formulation.set_weight`)."""
        self.formulation.set_weight(task, weight)

    def add_contact(self, contact: SoleContact) -> None:
        """Hold sole ``contact.name`` (one of the spec's soles, removed by :meth:`remove_contact`)
        with ``contact``, which from now on is that sole's contact (a reset or a restore keeps it;
        they put the spec's own back before, and dropped a contact that was no sole). The standing
        QP's support and CoM task read its contacts as soles: another contact is refused."""
        if not isinstance(contact, SoleContact):
            raise InvalidConfigError(f"a contact must be a SoleContact, got {type(contact).__name__}", "contact")
        name = contact.name
        if name not in self._sole_contacts:
            raise InvalidConfigError(
                f"contact {name!r} is none of the soles ({', '.join(self._sole_contacts)}): the standing QP's "
                "support reads its contacts as its soles",
                "contact",
            )
        if name in self.released:
            raise InvalidConfigError(f"sole {name!r} is released: restore_sole puts it back", "contact")
        if contact.frame_id != self._sole_contacts[name].frame_id:
            raise InvalidConfigError(f"contact {name!r} is not on the sole's frame", "frame_id")
        self.formulation.add_contact(contact)
        self._sole_contacts[name] = contact

    # -- references ----------------------------------------------------------------------------
    @property
    def rate_hz(self) -> float:
        return self.gains.rate_hz

    @property
    def com_ref(self) -> np.ndarray:
        """(3,) CoM reference [m]; writable in place (a fallback lowers its height)."""
        return self.com_task.com_ref

    @com_ref.setter
    def com_ref(self, value: np.ndarray) -> None:
        com_ref = np.array(value, dtype=float)
        if com_ref.shape != (3,) or not np.isfinite(com_ref).all():
            raise InvalidConfigError(f"com_ref must be 3 finite numbers (x, y, z) [m], got {value!r}", "com_ref")
        self.com_task.com_ref = com_ref

    @property
    def support_box(self) -> np.ndarray:
        return self.com_task.support_box

    @property
    def torso_ref(self) -> np.ndarray:
        return self.torso_task.rotation_ref

    def reset(self, q_ref: np.ndarray) -> None:
        """Take the references from q_ref: the posture, the CoM height, the torso orientation and
        the support box of the active contacts (the CoM reference over their centre); released
        soles are restored first, and every sole's contact is put back in the spec's order (one
        removed and added again by hand, as a step does, came back last: the next episode's
        rows in another order, its torques 1e-9 N m off a fresh controller's)."""
        model, data = self.model, self.data
        q_ref = self._configuration(q_ref, "q_ref")
        norm = float(np.linalg.norm(q_ref[3:7]))
        if abs(norm - 1.0) > 1e-3:  # a reference's base rotation of another size scaled every reference
            raise InvalidConfigError(f"q_ref: the base quaternion (x y z w) has norm {norm:.4f}, not 1", "q_ref")
        joints = q_ref[7:]
        low, high = model.lowerPositionLimit[7:], model.upperPositionLimit[7:]
        outside = np.flatnonzero((joints < low - 1e-9) | (joints > high + 1e-9))
        if outside.size:  # a posture reference past a range: the posture task pulls the joint into its stop
            k = int(outside[0])
            name = model.names[int(np.searchsorted(model.idx_qs, k + 7, side="right")) - 1]
            raise InvalidConfigError(
                f"q_ref: joint {name} at {joints[k]:.4g} rad is outside its range [{low[k]:.4g}, {high[k]:.4g}]",
                "q_ref",
            )
        self.q_ref = q_ref
        for name in list(self.released):  # a new episode stands on both soles
            self._restore(name)
        if [c.name for c in self.formulation.contacts] != list(self._sole_contacts):
            self._contacts_in_spec_order()
        for backend in self._backends.values():  # an episode does not depend on the one before
            cold_start = getattr(backend, "cold_start", None)
            if cold_start is not None:
                cold_start()
        pin.framesForwardKinematics(model, data, self.q_ref)
        com = pin.centerOfMass(model, data, self.q_ref)
        self._support_from_placements()
        self.com_task.com_ref[2] = com[2]
        self.torso_task.rotation_ref = data.oMf[self.torso_task.frame_id].rotation.copy()
        self.posture_task.q_ref = self.q_ref

    def set_support(self, q: np.ndarray) -> None:
        """The CoM task's support box and capture-point reference (their centre) from the active
        contacts' soles at configuration ``q``; the CoM height reference is kept (a stepping
        controller calls this when a contact is made or broken)."""
        pin.framesForwardKinematics(self.model, self.data, self._measured(q))
        height = float(self.com_task.com_ref[2])
        self._support_from_placements()
        self.com_task.com_ref[2] = height

    def _configuration(self, q: np.ndarray, field: str) -> np.ndarray:
        """``q`` as a float array of this robot's nq finite numbers, refused by ``field`` otherwise."""
        try:
            array = np.array(q, dtype=float)
        except (TypeError, ValueError):
            array = np.empty(0)
        if array.shape != (self.model.nq,) or not np.isfinite(array).all():
            raise InvalidConfigError(
                f"{field} must be {self.model.nq} finite numbers, a configuration of {self.spec.name}", field
            )
        return array

    def _measured(self, q: np.ndarray) -> np.ndarray:
        """A measured configuration (the plugins' and fallbacks' per-tick calls), checked as
        :meth:`_configuration` does, its base quaternion normalised rather than refused (a unit
        one left to the bit: the simulations' trajectories stay theirs)."""
        array = self._configuration(q, "q")
        norm = float(np.linalg.norm(array[3:7]))
        if norm > 0 and abs(norm - 1.0) > 1e-9:
            array[3:7] /= norm
        return array

    def _support_from_placements(self) -> None:
        data = self.data
        contacts = self.formulation.contacts
        corners_xy = self._sole_corners(0.0)
        margin = self.gains.zmp_margin_m
        sole_mid = np.mean([data.oMf[c.frame_id].translation for c in contacts], axis=0)
        task = self.com_task
        task.support_box = np.array([corners_xy.min(axis=0) + margin, corners_xy.max(axis=0) - margin])
        # The active soles' hull, each sole shrunk by the margin.
        self.support_edges = polygon_edges(hull_vertices([(x, y) for x, y in self._sole_corners(margin).tolist()]))
        task.support_edges = self.support_edges if self.gains.polygon_zmp else None
        task.com_ref = np.array([sole_mid[0], sole_mid[1], 0.0])
        task.ground_z_m = float(sole_mid[2])

    def _sole_corners(self, shrink_m: float) -> np.ndarray:
        """(4 per active sole, 2) the active soles' corners (x, y) on the ground [m], each sole
        shrunk by ``shrink_m`` [m] on every side."""
        corners = []
        for contact in self.formulation.contacts:
            placement = self.data.oMf[contact.frame_id]
            rotation, translation = placement.rotation, placement.translation  # each read a copy
            for x, y in self.soles[contact.name].corners_local(shrink_m):
                corners.append((rotation @ np.array([x, y, 0.0]) + translation)[:2])
        return np.array(corners)

    # -- one tick ------------------------------------------------------------------------------
    def compute(self, q: np.ndarray, v: np.ndarray) -> ControlOutput:
        """Torques for state (q, v); on solver failure ``solved`` is False and ``tau`` is NaN.

        The per-tick path checks nothing: (q, v) of this robot's sizes, as the control loop reads
        them; a non-finite state fails the solve before any solver sees it (the next one starts
        warm from the last good solution; only a NaN iterate inside OSQP makes it start cold)."""
        t0 = time.perf_counter()
        f = self.formulation
        if self._backend_revision != f.revision:  # the contact set changed since the last tick
            self._build_backend()
        terms = f.update(q, v)
        t1 = time.perf_counter()
        result = self.backend.solve(f.H, f.g, f.A, f.l, f.u)
        t2 = time.perf_counter()
        if result.x is None:
            tau = np.full(self.nj, np.nan)
            solved = False
        else:
            tau = self.actuation.torques(f.blocks[self.actuation.name], result.x, terms)
            solved = True
        return ControlOutput(tau, solved, result.status, result.iterations, t2 - t1, time.perf_counter() - t0)
