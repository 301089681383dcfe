"""The whole-body QP as a formulation: constraints, contacts and tasks, stacked into H, g, A, l, u.

Formulation (TSID-like, 6D contact wrenches instead of 4 corner forces, which halves the force
variables and states the CoP constraint directly):

    x = [dv (nv), w_left (6), w_right (6), s_com (3), s_torso (3)],
        w = [f; tau] in the sole frame at its origin, s = task residuals
    floating-base rows:   M[:6] dv + h[:6] = sum_k J_k[:, :6]' w_k
    feet held:            J_k dv + dJ_k v = -kd J_k v                   (LOCAL frame, per sole)
    task residuals:       J_com dv - s_com = a_com_des - dJ_com v,  J_torso dv - s_torso = ...
    per sole:             fz >= f_min,  |fx|, |fy| <= mu fz,  CoP inside the shrunk rectangle
    torque limits:        -tau_max <= M[6:] dv + h[6:] - sum_k J_k[:, 6:]' w_k <= tau_max
    cost:                 w_com |s_com|^2 + w_torso |s_torso|^2 + w_posture |dv_j - a_j|^2
                          + w_force |w|^2

The task residuals keep the Hessian diagonal and constant: the dense J'J blocks of the CoM and
torso tasks become a few constraint rows, which makes OSQP's KKT factorisation much sparser.

CoM task: the capture point xi = c + c_dot / omega0 is driven to the support polygon's centre with
xi_dot = -k (xi - xi_ref), i.e. a desired ZMP p = xi + k / omega0 (xi - xi_ref) clamped inside the
support box, and the LIPM acceleration c_ddot = omega0^2 (c - p). Torques are recovered from the
actuated rows of the dynamics after the solve.

Stacking. Columns: dv, then each contact's wrench in contact order, then each task's slack in
task order. Rows: the equality constraints (floating-base dynamics), each contact's motion rows,
each task's residual rows, each contact's wrench rows, the inequality constraints (torque limits).
Every part states its own rows, constant entries, Hessian diagonal, gradient and structural
sparsity; the formulation only works out the offsets. Contacts and tasks are added and removed by name,
which rebuilds the arrays (the problem's size changes) and bumps :attr:`Formulation.revision`,
the signal for a solver workspace to be set up again (:meth:`Formulation.change` makes several
edits in one rebuild). The arrays of the last few part sets are kept: a switch back to one of
them (a stepping controller's double support after a step, a sole released and restored) takes
its arrays again, the parts' constant entries written anew, instead of stacking it from nothing.
Rebuilt rather than kept with its wrench
forced to zero: a kept contact would leave its 6 columns and 15 rows in every tick's KKT system,
with its motion rows to relax and fz >= f_min to turn into fz = 0; contacts change about once a
step, and a rebuild costs one OSQP setup and that tick's warm start (about 1.5 ms on Talos,
benchmarks/controller_tick.py).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from controller.constraints.constraint import Constraint
from controller.contacts.sole_contact import SoleContact
from controller.kinematic_tree import KinematicTree
from controller.layout import RowBlock, VariableLayout
from controller.tasks.posture_task import PostureTask
from controller.tasks.task import Task
from controller.whole_body_terms import WholeBodyTerms
from robots.errors import InvalidConfigError
from robots.numbers import is_integer

REGULARISATION = 1e-8  # Hessian diagonal of the variables no task weighs (keeps it definite for dense solvers)
KEPT_STACKINGS = 8  # part sets whose arrays are kept for a switch back (a stepping controller uses four)
# What one part set's stacking is: the layout, the arrays and the row blocks (views into them).
_STACKED = (
    "layout",
    "n",
    "m",
    "A",
    "l",
    "u",
    "g",
    "equality",
    "blocks",
    "_contact_rows",
    "_constraint_rows",
    "_task_rows",
    "H",
)


def _motion(name: str) -> str:
    return f"{name}/motion"


def _wrench(name: str) -> str:
    return f"{name}/wrench"


class Formulation:
    """The QP  min 1/2 x'Hx + g'x  s.t.  l <= A x <= u  of ``constraints``, ``contacts`` and ``tasks``.

    Call :meth:`update` each tick, then solve (H, g, A, l, u); the arrays keep their identity
    between ticks and are replaced only when a contact is added or removed.

    Parameters
    ----------
    model : the Pinocchio model (free flyer first).
    constraints, contacts, tasks : the parts, each with a unique name.
    """

    def __init__(
        self,
        model: pin.Model,
        constraints: Sequence[Constraint],
        contacts: Sequence[SoleContact],
        tasks: Sequence[Task],
        data: pin.Data | None = None,
    ) -> None:
        self.model = model
        self.nv = model.nv
        self.terms = WholeBodyTerms(model, data)
        self.tree = KinematicTree(model)
        self.constraints = tuple(constraints)
        self._tasks: list[Task] = list(tasks)
        self._contacts: list[SoleContact] = list(contacts)
        self.revision = 0
        # Part ids -> (the parts, held so that their ids stay theirs; the stacking's attributes).
        self._kept: dict[tuple[int, ...], tuple[tuple[object, ...], dict[str, object]]] = {}
        for constraint in self.constraints:
            constraint.check_model(self.nv)
        self._check_parts(self._contacts, self._tasks)
        self._check_names(self._contacts, self._tasks)
        self._build()

    # -- the contact set ------------------------------------------------------------------
    @property
    def contacts(self) -> tuple[SoleContact, ...]:
        """The active contacts, in stacking order."""
        return tuple(self._contacts)

    def contact(self, name: str) -> SoleContact:
        for contact in self._contacts:
            if contact.name == name:
                return contact
        raise InvalidConfigError(f"no active contact {name!r}", "contact")

    def remove_contact(self, name: str) -> SoleContact:
        """Drop contact ``name`` (its wrench columns and its rows); returns it for a later add."""
        self.contact(name)  # refused by name: no active contact
        (contact,) = self.change(remove=(name,))
        assert isinstance(contact, SoleContact)
        return contact

    def add_contact(self, contact: SoleContact) -> None:
        """Append ``contact`` after the active ones (its columns and rows come last of their kind)."""
        self._check_parts([contact], ())
        self.change(add=(contact,))

    def change(self, remove: Sequence[str] = (), add: Sequence[SoleContact | Task] = ()) -> list[SoleContact | Task]:
        """Drop the contacts and tasks named in ``remove``, then append ``add`` (each contact after
        the active contacts, each task after the active tasks, in the order given), with one
        rebuild: what :meth:`remove_contact`, :meth:`remove_task`, :meth:`add_contact` and
        :meth:`add_task` in that order give, in the time of one of them (a stepping controller's
        lift-off and touchdown each swap a contact for a task; two rebuilds were 0.2-0.4 ms of a
        G1 tick that switched). Refused whole, the formulation unchanged, on a name that is no
        active part, one named twice, a part whose name would be taken (or is added twice), or one
        part given as ``add`` instead of a sequence of them. Returns the removed parts in the
        order named."""
        if isinstance(remove, str):  # one name, not its letters
            raise InvalidConfigError(f"remove must be a sequence of names, got the string {remove!r}", "remove")
        if isinstance(add, (SoleContact, Task)):  # one part, not a sequence of them
            raise InvalidConfigError(
                f"add must be a sequence of parts, got one {type(add).__name__} {add.name!r}", "add"
            )
        removed: list[SoleContact | Task] = []
        active: list[SoleContact | Task] = [*self._contacts, *self._tasks]
        for name in remove:
            part = next((p for p in active if p.name == name), None)
            if part is None:
                raise InvalidConfigError(f"no active contact or task {name!r}", "remove")
            if any(p is part for p in removed):
                raise InvalidConfigError(f"{name!r} is named twice in remove", "remove")
            removed.append(part)
        gone = {id(p) for p in removed}
        contacts = [c for c in self._contacts if id(c) not in gone]
        tasks = [t for t in self._tasks if id(t) not in gone]
        added_contacts = [p for p in add if isinstance(p, SoleContact)]
        added_tasks = [p for p in add if not isinstance(p, SoleContact)]
        for kind, kept, added in (("contact", contacts, added_contacts), ("task", tasks, added_tasks)):
            names: list[object] = [p.name for p in kept]
            for part in added:
                part_name = getattr(part, "name", None)  # a part that is none is refused below
                if isinstance(part_name, str) and part_name in names:
                    where = "is already active" if any(p.name == part_name for p in kept) else "is added twice"
                    raise InvalidConfigError(f"{kind} {part_name!r} {where}", kind)
                names.append(part_name)
        self._check_parts(added_contacts, added_tasks)  # each a part of its kind, its frames the model's
        contacts += added_contacts
        tasks += added_tasks
        self._check_names(contacts, tasks)  # unique across constraints, contacts and tasks
        self._contacts, self._tasks = contacts, tasks
        if not self._take_kept():
            self._build()
        return removed

    # -- the task set ----------------------------------------------------------------------
    @property
    def tasks(self) -> tuple[Task, ...]:
        """The active tasks, in stacking order."""
        return tuple(self._tasks)

    def add_task(self, task: Task) -> None:
        """Append ``task`` after the active ones (e.g. a stepping controller's swing-foot task);
        rebuilds the arrays as a contact change does."""
        self._check_parts((), [task])
        self.change(add=(task,))

    def remove_task(self, name: str) -> Task:
        """Drop task ``name`` (its slack columns, rows and weights); returns it for a later add."""
        if not any(t.name == name for t in self._tasks):
            raise InvalidConfigError(f"no active task {name!r}", "task")
        (task,) = self.change(remove=(name,))
        assert isinstance(task, Task)
        return task

    def set_weight(self, name: str, weight: float) -> None:
        """Change task ``name``'s weight: the task's and the Hessian's together (a solver
        workspace sees the new Hessian on its next solve; the problem's structure is unchanged)."""
        for task in self._tasks:
            if task.name == name:
                task._set_weight(weight)
                self.H[np.diag_indices(self.n)] = self._hessian_diagonal()
                return
        raise InvalidConfigError(f"no active task {name!r}", "task")

    def _check_parts(self, contacts: Sequence[SoleContact], tasks: Sequence[Task]) -> None:
        """Each part a Task or SoleContact, and every frame it names one of the model's (the names:
        :meth:`_check_names`, on the whole set)."""
        for kind, parts, cls in (("contact", contacts, SoleContact), ("task", tasks, Task)):
            for part in parts:
                if not isinstance(part, cls):
                    raise InvalidConfigError(f"a {kind} must be a {cls.__name__}, got {type(part).__name__}", kind)
                frame_id = getattr(part, "frame_id", None)  # a user's part may hold frames otherwise
                frame = is_integer(frame_id)
                if frame and not 0 <= frame_id < self.model.nframes:  # type: ignore[operator]
                    raise InvalidConfigError(
                        f"{kind} {part.name!r}: frame_id {frame_id} is not one of the model's {self.model.nframes} "
                        "frames (model.getFrameId gives nframes for a name it lacks)",
                        "frame_id",
                    )
                q_ref = part.q_ref if isinstance(part, PostureTask) else None  # a whole configuration
                if q_ref is not None and np.shape(q_ref) != (self.model.nq,):
                    raise InvalidConfigError(
                        f"{kind} {part.name!r}: q_ref must be a configuration of the model's nq {self.model.nq}, "
                        f"got shape {np.shape(q_ref)}",
                        "q_ref",
                    )

    def _check_names(self, contacts: Sequence[SoleContact], tasks: Sequence[Task]) -> None:
        """The names of the constraints, ``contacts`` and ``tasks`` unique (the parts checked by
        :meth:`_check_parts` when they came in)."""
        names = [c.name for c in self.constraints] + [c.name for c in contacts] + [t.name for t in tasks]
        if len(set(names)) != len(names):
            raise InvalidConfigError(f"names of constraints, contacts and tasks must be unique: {names}", "name")

    # -- stacking ---------------------------------------------------------------------------
    def _build(self) -> None:
        """Lay the variables and rows out, allocate the arrays and write the constant entries."""
        nv, contacts = self.nv, self._contacts
        layout = VariableLayout.stack(
            nv,
            [(c.name, c.n_wrench) for c in contacts],
            [(t.name, t.n_slack) for t in self.tasks if t.n_slack],
        )
        equalities = [c for c in self.constraints if c.equality]
        inequalities = [c for c in self.constraints if not c.equality]
        sizes: list[tuple[str, int, bool]] = [
            *((c.name, c.n_rows(nv), True) for c in equalities),
            *((_motion(c.name), c.n_motion_rows, True) for c in contacts),
            *((t.name, t.n_slack, t.equality) for t in self.tasks),
            *((_wrench(c.name), c.n_wrench_rows, False) for c in contacts),
            *((c.name, c.n_rows(nv), False) for c in inequalities),
        ]
        n, m = layout.n, sum(size for _, size, _ in sizes)
        self.layout = layout
        self.n, self.m = n, m
        self.A = np.zeros((m, n))
        self.l = np.full(m, -np.inf)
        self.u = np.full(m, np.inf)
        self.g = np.zeros(n)
        self.equality = np.zeros(m, dtype=bool)
        self.blocks: dict[str, RowBlock] = {}
        start = 0
        for name, size, equality in sizes:
            rows = slice(start, start + size)
            A = self.A[rows]
            self.blocks[name] = RowBlock(name, rows, A, self.l[rows], self.u[rows], equality, A[:, layout.dv])
            self.equality[rows] = equality
            start += size
        # What update() walks every tick: each part with its rows, looked up once here.
        self._contact_rows = [(c, self.blocks[_motion(c.name)]) for c in contacts]
        self._constraint_rows = [(c, self.blocks[c.name]) for c in self.constraints]
        self._task_rows = [(t, self.blocks[t.name]) for t in self.tasks]
        for contact in contacts:
            contact.setup(self.blocks[_wrench(contact.name)], layout)
        for task in self.tasks:
            task.setup(self.blocks[task.name], layout)
        self.H = np.diag(self._hessian_diagonal())
        self.revision += 1
        parts = (*contacts, *self._tasks)
        if len(self._kept) >= KEPT_STACKINGS:  # the oldest goes
            del self._kept[next(iter(self._kept))]
        self._kept[tuple(map(id, parts))] = (parts, {name: getattr(self, name) for name in _STACKED})

    def _take_kept(self) -> bool:
        """Take the kept stacking of the current parts, if there is one: its arrays as the last
        tick of that part set left them (every tick's entries are written by :meth:`update`), the
        parts' constant entries and the Hessian's weights written again (a weight set since, or a
        part's constants, are the part's now). False when none is kept."""
        key = tuple(map(id, (*self._contacts, *self._tasks)))
        kept = self._kept.pop(key, None)
        if kept is None:
            return False
        self._kept[key] = kept  # the most recent again
        for name, value in kept[1].items():
            setattr(self, name, value)
        for contact in self._contacts:
            contact.setup(self.blocks[_wrench(contact.name)], self.layout)
        for task in self._tasks:
            task.setup(self.blocks[task.name], self.layout)
        self.H[np.diag_indices(self.n)] = self._hessian_diagonal()
        self.revision += 1
        return True

    def _hessian_diagonal(self) -> np.ndarray:
        """(n,) the tasks' weights on their columns, REGULARISATION on the rest and as the floor
        under a weight (a weight of 0 made H singular: OSQP and DAQP both said solved, with torques
        157 N m apart)."""
        diagonal = np.zeros(self.n)
        for task in self.tasks:
            for weight in task.weights(self.layout):
                # Added up: two tasks on the same columns (a second posture task) weigh both; the
                # last one's weight alone was kept, and set_weight on the first changed nothing.
                diagonal[weight.columns] += weight.value
        return np.maximum(diagonal, REGULARISATION)

    def sparsity(self) -> tuple[np.ndarray, np.ndarray]:
        """Structural non-zeros of H (n, n) and A (m, n), from the kinematic tree alone."""
        tree, layout, contacts = self.tree, self.layout, self._contacts
        a_mask = np.zeros((self.m, self.n), dtype=bool)
        for constraint in self.constraints:
            a_mask[self.blocks[constraint.name].rows] = constraint.structure(tree, layout, contacts)
        for contact in contacts:
            a_mask[self.blocks[_motion(contact.name)].rows] = contact.motion_structure(tree, layout)
            a_mask[self.blocks[_wrench(contact.name)].rows] = contact.wrench_structure(layout)
        for task in self.tasks:
            a_mask[self.blocks[task.name].rows] = task.structure(tree, layout)
        return np.eye(self.n, dtype=bool), a_mask

    def update(self, q: np.ndarray, v: np.ndarray) -> WholeBodyTerms:
        """Fill H, g, A, l, u for state (q, v); returns the tick's whole-body terms.

        Contacts first (their Jacobians are what the constraints map the wrenches with), then the
        constraints, then the tasks.
        """
        terms, layout, contacts = self.terms, self.layout, self._contacts
        terms.update(q, v)
        self.g[:] = 0.0  # the tasks add their gradients into it
        for contact, motion_rows in self._contact_rows:
            contact.update(terms, motion_rows, layout)
        for constraint, rows in self._constraint_rows:
            constraint.update(terms, rows, layout, contacts)
        for task, rows in self._task_rows:
            task.update(terms, rows, self.g, layout)
        return terms

    def rows(self, name: str) -> RowBlock:
        """The row block of a constraint or task by name, or ``<contact>/motion``, ``<contact>/wrench``."""
        try:
            return self.blocks[name]
        except KeyError:
            raise InvalidConfigError(f"no rows named {name!r}; have {', '.join(self.blocks)}", "rows") from None
