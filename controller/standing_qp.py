"""Whole-body standing QP: joint accelerations and sole wrenches, torques from the actuated rows.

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
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from controller.gains import StandingGains
from controller.qp_solvers import QPBackend, make_backend
from robots.pinocchio_model import build_pinocchio_model
from robots.spec import RobotSpec

_LOCAL = pin.ReferenceFrame.LOCAL
_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
GRAVITY_MPS2 = 9.81


@dataclass(frozen=True)
class ControlOutput:
    """One controller tick: joint torques [N m] (Pinocchio joint order) and solver figures."""

    tau: np.ndarray
    solved: bool
    status: str
    iterations: int
    solve_time_s: float
    total_time_s: float


class StandingQP:
    """Standing controller for one robot; call :meth:`reset` then :meth:`compute` each tick."""

    def __init__(self, spec: RobotSpec, gains: StandingGains, solver: str = "osqp") -> None:
        self.spec = spec
        self.gains = gains
        self.model = build_pinocchio_model(spec)
        self.data = self.model.createData()
        nv = self.model.nv
        self.nv = nv
        self.nj = nv - 6
        self.n = nv + 18
        self._c_com = slice(nv + 12, nv + 15)
        self._c_torso = slice(nv + 15, nv + 18)
        self._sole_frames = [self.model.getFrameId(s.frame) for s in spec.soles]
        self._torso_frame = self.model.getFrameId(spec.torso_link)
        self.tau_max = np.array(self.model.effortLimit[6:])
        self._zero_a = np.zeros(nv)

        # Constant rows: per-sole wrench inequalities C w <= 0 and fz >= f_min.
        g = gains
        rows = []
        for sole in spec.soles:
            hx, hy = g.cop_margin * sole.length_m / 2, g.cop_margin * sole.width_m / 2
            mu = g.friction
            # w = [fx, fy, fz, tx, ty, tz]
            rows.append(
                np.array(
                    [
                        [1, 0, -mu, 0, 0, 0],
                        [-1, 0, -mu, 0, 0, 0],
                        [0, 1, -mu, 0, 0, 0],
                        [0, -1, -mu, 0, 0, 0],
                        [0, 0, -hx, 0, -1, 0],  # -ty / fz <= hx
                        [0, 0, -hx, 0, 1, 0],  # -ty / fz >= -hx
                        [0, 0, -hy, 1, 0, 0],  # tx / fz <= hy
                        [0, 0, -hy, -1, 0, 0],  # tx / fz >= -hy
                    ],
                    dtype=float,
                )
            )
        self._wrench_rows = rows
        # Row layout of A.
        self._r_dyn = slice(0, 6)
        self._r_feet = slice(6, 18)
        self._r_com = slice(18, 21)
        self._r_torso = slice(21, 24)
        self._r_wrench = slice(24, 24 + 2 * 9)
        self._r_tau = slice(42, 42 + self.nj)
        self.m = 42 + self.nj
        self.A = np.zeros((self.m, self.n))
        self.l = np.full(self.m, -np.inf)
        self.u = np.full(self.m, np.inf)
        self.A[self._r_com, self._c_com] = -np.eye(3)
        self.A[self._r_torso, self._c_torso] = -np.eye(3)
        for k in range(2):
            base = 24 + 9 * k
            cols = slice(nv + 6 * k, nv + 6 * k + 6)
            self.A[base : base + 8, cols] = rows[k]
            self.u[base : base + 8] = 0.0
            self.A[base + 8, nv + 6 * k + 2] = 1.0
            self.l[base + 8] = g.min_normal_force_n
        equality = np.zeros(self.m, dtype=bool)
        equality[:24] = True
        self.equality_rows = equality
        # Constant diagonal Hessian (a tiny weight on the base keeps it definite for dense solvers).
        diagonal = np.full(self.n, 1e-8)
        diagonal[6:nv] = g.posture_weight
        diagonal[nv : nv + 12] = g.force_weight
        diagonal[self._c_com] = g.com_weight
        diagonal[self._c_torso] = g.torso_weight
        self.H = np.diag(diagonal)
        self.g = np.zeros(self.n)
        self._symmetrize = True
        h_pattern, a_pattern = self._sparsity_patterns()
        self.backend: QPBackend = make_backend(solver, self.n, self.m, equality, h_pattern, a_pattern)
        self._dt = 1.0 / g.rate_hz
        self.q_ref = np.zeros(self.model.nq)
        self.com_ref = np.zeros(3)
        self.torso_ref = np.eye(3)
        self.support_box = np.zeros((2, 2))
        self._ground_z = 0.0

    def _sparsity_patterns(self) -> tuple[np.ndarray, np.ndarray]:
        """Structural non-zeros of H and A, from the kinematic tree (never from sampled states).

        M[i, j] can be non-zero only when the joints of dofs i and j lie on one branch (one
        supports the other); a frame Jacobian's column only for a joint that supports the frame;
        Jcom is dense. The pattern is therefore a function of the model alone: sampling states,
        as before, let an entry that is zero up to rounding drop in or out of the pattern with the
        process's random state, and with it OSQP's factorisation and the last bits of a trajectory.
        """
        model, nv = self.model, self.nv
        joint_of_dof = np.zeros(nv, dtype=int)
        for j in range(1, model.njoints):
            joint = model.joints[j]
            joint_of_dof[joint.idx_v : joint.idx_v + joint.nv] = j
        supports = np.zeros((model.njoints, model.njoints), dtype=bool)  # [j, k]: k is j or above j
        for j in range(model.njoints):
            supports[j, list(model.supports[j])] = True
        on_branch = (supports | supports.T)[np.ix_(joint_of_dof, joint_of_dof)]

        def moves(frame: int) -> np.ndarray:
            return supports[model.frames[frame].parentJoint][joint_of_dof]

        a_mask = self.A != 0  # the constant rows and columns
        a_mask[self._r_dyn, :nv] = on_branch[:6]
        a_mask[self._r_tau, :nv] = on_branch[6:]
        for k, frame in enumerate(self._sole_frames):
            sole_dofs = moves(frame)
            a_mask[6 + 6 * k : 12 + 6 * k, :nv] = sole_dofs
            cols = slice(nv + 6 * k, nv + 6 * k + 6)
            a_mask[self._r_dyn, cols] = True
            a_mask[self._r_tau, cols] = sole_dofs[6:, None]
        a_mask[self._r_com, :nv] = True
        a_mask[self._r_torso, :nv] = moves(self._torso_frame)
        pin.crba(self.model, self.data, pin.neutral(self.model))
        self._symmetrize = not np.array_equal(self.data.M, self.data.M.T)
        return self.H != 0, a_mask

    def reset(self, q_ref: np.ndarray) -> None:
        """Take the references (posture, CoM height, torso orientation, support box) from q_ref."""
        model, data = self.model, self.data
        self.q_ref = np.array(q_ref, dtype=float)
        pin.framesForwardKinematics(model, data, self.q_ref)
        com = pin.centerOfMass(model, data, self.q_ref)
        corners = []
        for sole, frame in zip(self.spec.soles, self._sole_frames, strict=True):
            placement = data.oMf[frame]
            for x, y in sole.corners_local():
                corners.append((placement.rotation @ np.array([x, y, 0.0]) + placement.translation)[:2])
        corners_xy = np.array(corners)
        m = self.gains.zmp_margin_m
        self.support_box = np.array([corners_xy.min(axis=0) + m, corners_xy.max(axis=0) - m])
        sole_mid = np.mean([data.oMf[f].translation for f in self._sole_frames], axis=0)
        self.com_ref = np.array([sole_mid[0], sole_mid[1], com[2]])
        self._ground_z = float(sole_mid[2])
        self.torso_ref = data.oMf[self._torso_frame].rotation.copy()

    def compute(self, q: np.ndarray, v: np.ndarray) -> ControlOutput:
        """Torques for state (q, v); on solver failure ``solved`` is False and ``tau`` is NaN."""
        t0 = time.perf_counter()
        h = self._assemble(q, v)
        A, H, grad, l, u = self.A, self.H, self.g, self.l, self.u
        t1 = time.perf_counter()
        result = self.backend.solve(H, grad, A, l, u)
        t2 = time.perf_counter()
        if result.x is None:
            tau = np.full(self.nj, np.nan)
            solved = False
        else:
            x = result.x
            tau = A[self._r_tau] @ x + h[6:]
            tau = np.clip(tau, -self.tau_max, self.tau_max)
            solved = True
        return ControlOutput(tau, solved, result.status, result.iterations, t2 - t1, time.perf_counter() - t0)

    def _assemble(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Fill H, g, A, l, u for state (q, v); returns the nonlinear effects h."""
        model, data, g, nv = self.model, self.data, self.gains, self.nv
        pin.computeAllTerms(model, data, q, v)
        M = data.M
        if self._symmetrize:  # Pinocchio 3's crba fills the upper triangle only; 4 fills both
            M = np.triu(M)
            M += np.triu(M, 1).T
        h = data.nle.copy()
        com, vcom = data.com[0], data.vcom[0]
        Jcom = data.Jcom
        pin.centerOfMass(model, data, q, v, self._zero_a)  # 2nd-order kinematics with dv = 0: drifts
        pin.updateFramePlacements(model, data)
        acom_drift = data.acom[0]

        A, l, u, grad = self.A, self.l, self.u, self.g
        J_soles = []
        for k, frame in enumerate(self._sole_frames):
            J = pin.getFrameJacobian(model, data, frame, _LOCAL)
            J_soles.append(J)
            drift = pin.getFrameAcceleration(model, data, frame, _LOCAL).vector
            rows = slice(6 + 6 * k, 12 + 6 * k)
            A[rows, :nv] = J
            target = -g.foot_kd * (J @ v) - drift
            l[rows] = target
            u[rows] = target
        # Dynamics: M dv - J' w = -h (floating base rows equalities, actuated rows = torques).
        A[self._r_dyn, :nv] = M[:6]
        A[self._r_tau, :nv] = M[6:]
        for k, J in enumerate(J_soles):
            cols = slice(nv + 6 * k, nv + 6 * k + 6)
            A[self._r_dyn, cols] = -J[:, :6].T
            A[self._r_tau, cols] = -J[:, 6:].T
        l[self._r_dyn] = -h[:6]
        u[self._r_dyn] = -h[:6]
        l[self._r_tau] = -self.tau_max - h[6:]
        u[self._r_tau] = self.tau_max - h[6:]

        # CoM task with capture-point feedback.
        height = max(float(com[2]) - self._ground_z, 0.05)  # CoM height over the soles
        omega = np.sqrt(GRAVITY_MPS2 / height)
        xi = com[:2] + vcom[:2] / omega
        zmp_des = xi + (g.dcm_gain / omega) * (xi - self.com_ref[:2])
        zmp_des = np.clip(zmp_des, self.support_box[0] - g.cmp_margin_m, self.support_box[1] + g.cmp_margin_m)
        acom_des = np.empty(3)
        acom_des[:2] = omega**2 * (com[:2] - zmp_des)
        acom_des[2] = g.com_height_kp * (self.com_ref[2] - com[2]) - g.com_height_kd * vcom[2]

        # Torso orientation task (angular rows, world-aligned).
        J_torso = pin.getFrameJacobian(model, data, self._torso_frame, _WORLD_ALIGNED)[3:]
        rotation = data.oMf[self._torso_frame].rotation
        error = pin.log3(self.torso_ref @ rotation.T)
        omega_torso = J_torso @ v
        drift_torso = pin.getFrameAcceleration(model, data, self._torso_frame, _WORLD_ALIGNED).angular
        atorso_des = g.torso_kp * error - g.torso_kd * omega_torso - drift_torso

        # Posture task on the joints.
        ajoint_des = g.posture_kp * (self.q_ref[7:] - q[7:]) - g.posture_kd * v[6:]

        A[self._r_com, :nv] = Jcom
        l[self._r_com] = acom_des - acom_drift
        u[self._r_com] = l[self._r_com]
        A[self._r_torso, :nv] = J_torso
        l[self._r_torso] = atorso_des
        u[self._r_torso] = atorso_des
        grad[6:nv] = -g.posture_weight * ajoint_des
        return h
