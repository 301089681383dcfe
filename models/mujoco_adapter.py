"""Turn MuJoCo's state and contact forces into a :class:`~models.state.RobotState`.

MuJoCo's free joint stores the quaternion as (w, x, y, z), the linear velocity in the world frame
and the angular velocity in the body frame; Pinocchio wants (x, y, z, w) and the whole twist in
the base frame. Joints are mapped by name. Contact forces on each sole box are summed into one
wrench in the sole frame, as an ankle F/T sensor moved to the sole would give it.
"""

from __future__ import annotations

import mujoco
import numpy as np

from models.linalg import cross3
from models.state import RobotState
from robots.errors import InvalidStateError
from robots.scene import Scene

_VIEWS = ("_bound", "_xfrc_applied", "_site_xmat", "_site_xpos", "_subtree_com", "_cfrc_ext")  # _bind's


class MujocoStateReader:
    """Reads :class:`RobotState` from ``MjData`` of a :class:`~robots.scene.Scene`."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        model = scene.model
        self._nq = 7 + len(scene.joint_names)
        self._nv = 6 + len(scene.joint_names)
        self._model_nq = int(model.nq)
        self._root_qpos = int(model.jnt_qposadr[model.body_jntadr[scene.base_body_id]])
        self._root_dof = int(model.jnt_dofadr[model.body_jntadr[scene.base_body_id]])
        self._force6 = np.zeros(6)
        self._sole_bodies = [int(model.geom_bodyid[g]) for g in scene.sole_geom_ids]
        self._roots = [int(model.body_rootid[b]) for b in self._sole_bodies]
        colliding = [
            {
                g
                for g in range(model.ngeom)
                if model.geom_bodyid[g] == b and (model.geom_contype[g] or model.geom_conaffinity[g])
            }
            for b in self._sole_bodies
        ]
        self._sole_owns_body = all(c == {g} for c, g in zip(colliding, scene.sole_geom_ids, strict=True))
        self._rotation = np.zeros(9)
        self._sole_pairs = list(zip(self._sole_bodies, scene.sole_site_ids, strict=True))
        self._bound: mujoco.MjData | None = None  # the MjData whose views _bind kept
        # One gather each for q and v: MuJoCo's (x y z, w x y z, joints) to Pinocchio's
        # (x y z, x y z w, joints); the base's linear velocity is rotated afterwards.
        a, d = self._root_qpos, self._root_dof
        self._q_index = np.r_[a : a + 3, a + 4 : a + 7, a + 3, np.asarray(scene.qpos_adr, dtype=int)]
        self._v_index = np.r_[d : d + 6, np.asarray(scene.dof_adr, dtype=int)]

    def configuration(self, data: mujoco.MjData) -> np.ndarray:
        """q in Pinocchio's convention."""
        if data.qpos.shape[0] != self._model_nq:  # another scene's data (another robot's)
            raise InvalidStateError(
                f"data has {data.qpos.shape[0]} qpos, this {self.scene.spec.name} scene {self._model_nq}: "
                "MjData of another model",
                "data",
            )
        return data.qpos[self._q_index]

    def velocity(self, data: mujoco.MjData) -> np.ndarray:
        """v in Pinocchio's convention: base twist in the base frame."""
        v = data.qvel[self._v_index]
        # From qpos, not xmat: after mj_step, xmat still holds the pre-step pose.
        mujoco.mju_quat2Mat(self._rotation, data.qpos[self._root_qpos + 3 : self._root_qpos + 7])
        v[:3] = self._rotation.reshape(3, 3).T @ v[:3]
        return v

    def sole_wrenches(self, data: mujoco.MjData) -> np.ndarray:
        """(2, 6) contact wrench on each sole, in the sole frame, about the sole frame origin.

        When the sole box is the only colliding geom of its body (true of our scenes), the wrench is
        the body's external contact wrench ``cfrc_ext`` (one ``mj_rnePostConstraint``, ~2 us);
        otherwise the contacts on the sole geom are summed one by one. Both use the contact
        forces of the last step, with the positions they were computed at. ``cfrc_ext`` also
        holds the force applied to the body (``xfrc_applied``: a push on a foot, the viewer's
        drag): while one acts on a foot the contacts are summed, so it never reads as contact.
        """
        if not self._external_wrenches(data):
            return self.sole_wrenches_from_contacts(data)
        # On Python floats, in the order of the array arithmetic it replaced (``external[:3] +
        # cross3(c - p, f)``, ``R.T @ f``): the same bits on 10756 plant steps of pushed and falling
        # Talos and G1 runs, without some twenty small arrays a call.
        rows = []
        for root, (body, site) in zip(self._roots, self._sole_pairs, strict=True):
            t0, t1, t2, f0, f1, f2 = self._cfrc_ext[body].tolist()  # [torque about the subtree CoM, force]
            c0, c1, c2 = self._subtree_com[root].tolist()
            p0, p1, p2 = self._site_xpos[site].tolist()
            d0, d1, d2 = c0 - p0, c1 - p1, c2 - p2
            m0, m1, m2 = t0 + (d1 * f2 - d2 * f1), t1 + (d2 * f0 - d0 * f2), t2 + (d0 * f1 - d1 * f0)
            r0, r1, r2, r3, r4, r5, r6, r7, r8 = self._site_xmat[site].tolist()  # rotation, row-major
            rows.append(
                (
                    r0 * f0 + r3 * f1 + r6 * f2,
                    r1 * f0 + r4 * f1 + r7 * f2,
                    r2 * f0 + r5 * f1 + r8 * f2,
                    r0 * m0 + r3 * m1 + r6 * m2,
                    r1 * m0 + r4 * m1 + r7 * m2,
                    r2 * m0 + r5 * m1 + r8 * m2,
                )
            )
        return np.array(rows)

    def sole_normal_forces(self, data: mujoco.MjData) -> np.ndarray:
        """(2,) the normal force on each sole [N]: the z column of :meth:`sole_wrenches`, without
        the torques and the other force axes (a tick's sole loads for the standing QP's sole
        release, 9.5 us on Talos against 19-22 us as that column's arithmetic on arrays)."""
        if not self._external_wrenches(data):
            return self.sole_wrenches_from_contacts(data)[:, 2].copy()
        # The sole frame's z axis (its rotation's third column) dotted with the world force, on
        # Python floats in NumPy's order: the same sums as ``xmat[2::3] @ force[3:]``, without
        # the small arrays a tick (9 against 19 us with them, Talos).
        r, f = self._site_xmat.item, self._cfrc_ext.item
        return np.array([r(s, 2) * f(b, 3) + r(s, 5) * f(b, 4) + r(s, 8) * f(b, 5) for b, s in self._sole_pairs])

    def __getstate__(self) -> dict[str, object]:
        """A copy or a pickle keeps no views: bound to the copied MjData but reading the views'
        own copies, it would give stale loads without an error."""
        state = {k: v for k, v in self.__dict__.items() if k not in _VIEWS}
        state["_bound"] = None
        return state

    def _external_wrenches(self, data: mujoco.MjData) -> bool:
        """Whether the soles' wrenches can be read off ``cfrc_ext`` (each sole box its body's only
        colliding geom, no force applied to a foot), which is then computed; False: sum the
        contacts. Binds the views of ``data`` first."""
        if data is not self._bound:
            self._bind(data)
        xfrc, (left, right) = self._xfrc_applied, self._sole_bodies
        # Row by row through lists: 1.3 us a tick against 4 for the fancy index's .any()
        if not self._sole_owns_body or any(xfrc[left].tolist()) or any(xfrc[right].tolist()):
            return False
        mujoco.mj_rnePostConstraint(self.scene.model, data)
        return True

    def _bind(self, data: mujoco.MjData) -> None:
        """Keep views of ``data``'s arrays that the sole wrenches and loads read every tick (each
        attribute access of MjData makes a new array; the memory under them never moves)."""
        self._xfrc_applied = data.xfrc_applied
        self._site_xmat = data.site_xmat
        self._site_xpos = data.site_xpos
        self._subtree_com = data.subtree_com
        self._cfrc_ext = data.cfrc_ext
        self._bound = data

    def sole_wrenches_from_contacts(self, data: mujoco.MjData) -> np.ndarray:
        """(2, 6) sole wrenches summed contact by contact (the reference implementation)."""
        model = self.scene.model
        sites = self.scene.sole_site_ids
        wrenches = np.zeros((2, 6))
        ncon = data.ncon
        if ncon == 0:
            return wrenches
        contacts = data.contact
        geom = np.stack((contacts.geom1[:ncon], contacts.geom2[:ncon]), axis=1)
        frames = contacts.frame[:ncon].reshape(ncon, 3, 3)
        positions = contacts.pos[:ncon]
        for k, sole_geom in enumerate(self.scene.sole_geom_ids):
            # The force in the contact frame acts on geom2; geom1 receives its opposite.
            sign = np.where(geom[:, 1] == sole_geom, 1.0, np.where(geom[:, 0] == sole_geom, -1.0, 0.0))
            rows = np.nonzero(sign)[0]
            if len(rows) == 0:
                continue
            local = np.empty((len(rows), 3))
            for n, i in enumerate(rows):
                mujoco.mj_contactForce(model, data, int(i), self._force6)
                local[n] = self._force6[:3]
            forces = sign[rows, None] * np.einsum("nji,nj->ni", frames[rows], local)
            torques = cross3(positions[rows] - data.site_xpos[sites[k]], forces)
            rotation = data.site_xmat[sites[k]].reshape(3, 3)
            wrenches[k, :3] = rotation.T @ forces.sum(axis=0)
            wrenches[k, 3:] = rotation.T @ torques.sum(axis=0)
        return wrenches

    def joint_torques(self, data: mujoco.MjData) -> np.ndarray:
        """Actuator torques [N m] in joint_names order."""
        return np.array(data.qfrc_actuator[self.scene.dof_adr])

    def read(self, data: mujoco.MjData) -> RobotState:
        return RobotState(
            time_s=float(data.time),
            q=self.configuration(data),
            v=self.velocity(data),
            sole_wrenches=self.sole_wrenches(data),
            tau=self.joint_torques(data),
        )

    def write_configuration(self, data: mujoco.MjData, q: np.ndarray, v: np.ndarray | None = None) -> None:
        """Set MjData's qpos (and qvel) from Pinocchio-convention q (and v)."""
        for name, value, size in (("q", q, self._nq), ("v", v, self._nv)):
            if value is None and name == "v":
                continue
            array = np.asarray(value)
            if array.shape != (size,) or array.dtype.kind not in "fi" or not np.isfinite(array).all():
                raise InvalidStateError(
                    f"{name} must be {size} finite numbers for {self.scene.spec.name}, got shape {array.shape}", name
                )
        if data.qpos.shape[0] != self._model_nq:
            raise InvalidStateError(f"data is MjData of another model than this {self.scene.spec.name} scene", "data")
        norm = float(np.linalg.norm(np.asarray(q[3:7], dtype=float)))
        if abs(norm - 1.0) > 1e-3:  # a quaternion scaled by 1.5 wrote the base velocity 2.25 times over
            raise InvalidStateError(f"q's base quaternion (q[3:7]) has norm {norm:.4g}, not 1", "q")
        a = self._root_qpos
        data.qpos[a : a + 3] = q[:3]
        data.qpos[a + 3] = q[6]
        data.qpos[a + 4 : a + 7] = q[3:6]
        data.qpos[self.scene.qpos_adr] = q[7:]
        if v is not None:
            d = self._root_dof
            mujoco.mju_quat2Mat(self._rotation, data.qpos[a + 3 : a + 7])
            data.qvel[d : d + 3] = self._rotation.reshape(3, 3) @ v[:3]
            data.qvel[d + 3 : d + 6] = v[3:6]
            data.qvel[self.scene.dof_adr] = v[6:]
