"""Our standing QP against TSID on the same Talos standing problem, side by side in one run.

    pip install wheel eiquadprog cmeel-eigen jrl-cmakemodules cmeel-urdfdom-headers cmake
    CMEEL_JOBS=2 pip install --no-build-isolation --no-binary libtsid libtsid   # from source
    CMEEL_JOBS=2 pip install --no-build-isolation --no-binary tsid tsid         # about 10 min in all
    python benchmarks/tsid_compare.py [--seconds 8] [--runs 2] [--threshold]

(the build dependencies by hand and no build isolation: in an isolated build environment
libtsid's CMake finds no Eigen, and the bindings need the library built first; measured on
2026-12-18 with pin 4.1.0, eigenpy 3.13.0, cmeel-boost 1.90.0.)

Build TSID from source: PyPI's prebuilt ``tsid`` 1.10.0 wheel was compiled against another
Pinocchio than ``pin`` 4.1.0 and corrupts memory on its first RobotWrapper (MemoryError, or a
glibc malloc assertion); the same version built here against the installed ``pin`` runs.

The TSID controller is the same problem in TSID's terms: the same Pinocchio model, the two soles
as 6D contacts on their four corners (friction 0.5, 90 % of the sole, the same minimum normal
force in total, contact motion damped with the same foot gain), the CoM task with the PD that our
capture-point feedback amounts to (kp = k w, kd = w + k horizontally with k the DCM gain and w the
natural frequency; our height PD vertically), the torso orientation and posture tasks with our
gains and weights, the torque limits, TSID's eiquadprog solver (SolverHQuadProgFast). What cannot
be the same: our CoM task clamps its desired ZMP inside the support box; TSID's CoM task has no
such clamp. All run in the same MuJoCo loop (plant 1 kHz, controller 500 Hz) on the same push,
alternately: ours with OSQP (the default), ours with DAQP, TSID; ``--threshold`` also bisects
each one's forward abrupt push threshold (to ``--tolerance``, 4 %). The tick is the loop's (state read, model, QP,
torques), the same code around each controller.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
import pinocchio as pin
from script_errors import positive_float, positive_int, run_main
from steady import WARMUP_NOTE, steady

from controller.gains import gains_for
from controller.interface import ControlOutput
from controller.loop import ControlLoop
from controller.standing_qp import StandingQP
from robots import load_spec
from robots.pinocchio_model import build_pinocchio_model, standing_configuration
from robots.scene import build_scene
from robots.spec import RobotSpec
from safety_monitor.data.calibration import threshold_n
from safety_monitor.data.simulate import make_push


class TsidStanding:
    """The standing problem in TSID, with the loop's Controller interface."""

    def __init__(self, spec: RobotSpec) -> None:
        import tsid

        self.spec = spec
        self.gains = gains_for(spec.name)
        self._model = build_pinocchio_model(spec)
        self.robot = tsid.RobotWrapper(self._model, tsid.FLOATING_BASE_SYSTEM, False)
        self._tsid = tsid
        self.formulation: object | None = None

    @property
    def rate_hz(self) -> float:
        return self.gains.rate_hz

    @property
    def model(self) -> pin.Model:
        return self._model

    @property
    def nv(self) -> int:
        return int(self._model.nv)

    @property
    def nj(self) -> int:
        return int(self._model.nv) - 6

    def reset(self, q_ref: np.ndarray) -> None:
        tsid, g, robot = self._tsid, self.gains, self.robot
        formulation = tsid.InverseDynamicsFormulationAccForce("tsid", robot, False)
        v0 = np.zeros(self.nv)
        formulation.computeProblemData(0.0, q_ref, v0)
        data = formulation.data()
        self._time_s = 0.0
        contacts = []
        for sole in self.spec.soles:
            hx, hy = 0.5 * g.cop_margin * sole.length_m, 0.5 * g.cop_margin * sole.width_m
            points = np.array([[hx, hx, -hx, -hx], [hy, -hy, hy, -hy], [0.0, 0.0, 0.0, 0.0]])
            contact = tsid.Contact6d(
                f"contact_{sole.side}",
                robot,
                sole.frame,
                points,
                np.array([0.0, 0.0, 1.0]),
                g.friction,
                g.min_normal_force_n / 4,
                1e4,
            )
            contact.setKp(np.zeros(6))
            contact.setKd(g.foot_kd * np.ones(6))
            contact.setReference(robot.framePosition(data, robot.model().getFrameId(sole.frame)))
            formulation.addRigidContact(contact, g.force_weight)
            contacts.append(contact)
        com = robot.com(data)
        omega = math.sqrt(9.81 / float(com[2]))
        k = g.dcm_gain
        com_task = tsid.TaskComEquality("task-com", robot)
        com_task.setKp(np.array([k * omega, k * omega, g.com_height_kp]))
        com_task.setKd(np.array([omega + k, omega + k, g.com_height_kd]))
        formulation.addMotionTask(com_task, g.com_weight, 1, 0.0)
        soles = [robot.framePosition(data, robot.model().getFrameId(s.frame)).translation for s in self.spec.soles]
        com_ref = np.array([*(0.5 * (soles[0] + soles[1]))[:2], com[2]])
        self._com_traj = tsid.TrajectoryEuclidianConstant("traj-com", com_ref)
        com_task.setReference(self._com_traj.computeNext())
        torso = tsid.TaskSE3Equality("task-torso", robot, self.spec.torso_link)
        torso.setKp(g.torso_kp * np.ones(6))
        torso.setKd(g.torso_kd * np.ones(6))
        torso.setMask(np.array([0.0, 0.0, 0.0, 1.0, 1.0, 1.0]))
        formulation.addMotionTask(torso, g.torso_weight, 1, 0.0)
        torso_ref = robot.framePosition(data, robot.model().getFrameId(self.spec.torso_link))
        self._torso_traj = tsid.TrajectorySE3Constant("traj-torso", torso_ref)
        torso.setReference(self._torso_traj.computeNext())
        posture = tsid.TaskJointPosture("task-posture", robot)
        posture.setKp(g.posture_kp * np.ones(self.nj))
        posture.setKd(g.posture_kd * np.ones(self.nj))
        formulation.addMotionTask(posture, g.posture_weight, 1, 0.0)
        self._posture_traj = tsid.TrajectoryEuclidianConstant("traj-posture", q_ref[7:].copy())
        posture.setReference(self._posture_traj.computeNext())
        limits = tsid.TaskActuationBounds("task-torque-limits", robot)
        effort = self._model.effortLimit[6:]
        limits.setBounds(-effort, effort)
        formulation.addActuationTask(limits, 1.0, 0, 0.0)
        solver = tsid.SolverHQuadProgFast("eiquadprog")
        solver.resize(formulation.nVar, formulation.nEq, formulation.nIn)
        self.formulation, self.solver = formulation, solver
        self._tasks = (contacts, com_task, torso, posture, limits)  # kept alive with the formulation

    def compute(self, q: np.ndarray, v: np.ndarray) -> ControlOutput:
        t0 = time.perf_counter()
        formulation = self.formulation
        assert formulation is not None, "reset() first"
        problem = formulation.computeProblemData(self._time_s, q, v)  # type: ignore[attr-defined]
        self._time_s += 1.0 / self.rate_hz
        t1 = time.perf_counter()
        solution = self.solver.solve(problem)
        t2 = time.perf_counter()
        solved = solution.status == 0
        tau = formulation.getActuatorForces(solution) if solved else np.full(self.nj, np.nan)  # type: ignore[attr-defined]
        return ControlOutput(np.asarray(tau), solved, str(solution.status), 0, t2 - t1, time.perf_counter() - t0)


def _run(
    spec: RobotSpec, controller: object, force_n: float, seconds: float, stop_at_fall: bool = False
) -> tuple[ControlLoop, float]:
    scene = build_scene(spec)
    loop = ControlLoop(scene, controller)  # type: ignore[arg-type]
    loop.reset(standing_configuration(spec, build_pinocchio_model(spec)))
    push = make_push(spec, "abrupt", force_n, 1.0)
    torso = scene.torso_body_id
    start = time.perf_counter()

    def fallen(loop: ControlLoop) -> bool:
        heights = loop.record.com_height_m
        return stop_at_fall and bool(heights) and heights[-1] < spec.fall_height_m

    loop.run(seconds, lambda t: (torso, push.force(t)) if push.start_s <= t < push.end_s else None, stop=fallen)
    return loop, time.perf_counter() - start


def _falls(spec: RobotSpec, make: object, force_n: float) -> bool:
    loop, _ = _run(spec, make(), force_n, 4.0, stop_at_fall=True)  # type: ignore[operator]
    return min(loop.record.com_height_m) < spec.fall_height_m


def _threshold(spec: RobotSpec, make: object, guess_n: float, tolerance: float) -> tuple[float, float]:
    """Bisect to ``tolerance`` of the upper end; each trial printed with its wall time (TSID's
    runs at the edge of its threshold take minutes: eiquadprog fails slowly on a sagging robot)."""

    def falls(force_n: float) -> bool:
        start = time.perf_counter()
        fell = _falls(spec, make, force_n)
        print(
            f"    {force_n:7.1f} N: {'falls' if fell else 'stands'} ({time.perf_counter() - start:.1f} s)", flush=True
        )
        return fell

    low, high = guess_n, guess_n
    while not falls(high):
        high *= 1.3
    while falls(low):
        low /= 1.3
    while high - low > tolerance * high:
        middle = 0.5 * (low + high)
        if falls(middle):
            high = middle
        else:
            low = middle
    return low, high


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=positive_float, default=8.0)
    parser.add_argument("--runs", type=positive_int, default=2, help="alternated runs of each")
    parser.add_argument("--threshold", action="store_true", help="also bisect each one's forward abrupt threshold")
    parser.add_argument("--tolerance", type=positive_float, default=0.04, help="the bisection's relative bracket")
    args = parser.parse_args()
    try:  # before any run: it is the comparison's other half
        import tsid  # noqa: F401
    except ImportError:
        parser.error("this comparison needs TSID: pip install tsid")
    spec = load_spec("talos")
    makers = {
        "ours (StandingQP, OSQP)": lambda: StandingQP(spec, gains_for("talos")),
        "ours (StandingQP, DAQP)": lambda: StandingQP(spec, gains_for("talos"), solver="daqp"),
        "TSID (eiquadprog)": lambda: TsidStanding(spec),
    }
    force = 0.5 * threshold_n("talos", "abrupt")
    print(
        f"talos, {args.seconds:g} s, plant 1 kHz, controller 500 Hz, abrupt push of {force:.0f} N at 1 s; {WARMUP_NOTE}"
    )
    print(
        "| controller | run | tick p50 [us] | tick p99 [us] | QP solve p50 [us] | real-time factor | solver failures |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for run in range(args.runs):
        for name, make in makers.items():
            controller = make()
            solves: list[float] = []
            compute = controller.compute

            def timed(q: np.ndarray, v: np.ndarray, compute=compute, solves=solves) -> ControlOutput:  # type: ignore[no-untyped-def]
                out = compute(q, v)
                solves.append(out.solve_time_s)
                return out

            controller.compute = timed  # type: ignore[method-assign]
            loop, wall = _run(spec, controller, force, args.seconds)
            tick = steady(loop.record.controller_tick_s) * 1e6  # not the start's transient
            print(
                f"| {name} | {run + 1} | {np.percentile(tick, 50):.0f} | {np.percentile(tick, 99):.0f} | "
                f"{np.median(solves) * 1e6:.0f} | {args.seconds / wall:.2f} | {loop.counters.solver_failures} |"
            )
    if args.threshold:
        guess = threshold_n("talos", "abrupt")
        for name, make in makers.items():
            print(f"{name}:", flush=True)
            low, high = _threshold(spec, make, guess, args.tolerance)
            print(f"{name}: forward abrupt torso push threshold {low:.0f}-{high:.0f} N")


if __name__ == "__main__":
    run_main(main)
