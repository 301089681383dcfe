"""What a robot is, for this library: URDF source, posture, soles, pushed body and feature joints.

A :class:`RobotSpec` is plain data. Pinocchio and MuJoCo models are both built from it, and every
joint is referred to by name so the two libraries' different joint orders never matter.
"""

from __future__ import annotations

from dataclasses import dataclass

from robots.errors import InvalidConfigError
from robots.numbers import finite_float


def _check_names(
    owner: object, names: tuple[str, ...], what: str = "", field: str | None = None, optional: bool = False
) -> None:
    """Each of ``owner``'s fields ``names`` a non-empty string (or None where ``optional``),
    refused by ``field`` (default: its own name)."""
    for name in names:
        value = getattr(owner, name)
        if not ((optional and value is None) or (isinstance(value, str) and value)):
            kind = "a non-empty string or None" if optional else "a non-empty string"
            raise InvalidConfigError(f"{what}{name} must be {kind}, got {value!r}", field or name)


@dataclass(frozen=True)
class SoleSpec:
    """A flat rectangular sole.

    The sole frame sits at the centre of the rectangle, on the contact plane, z axis out of the
    foot (up when standing). ``parent_link`` is the URDF link the sole is rigidly attached to.
    When the URDF has no frame named ``frame``, ``offset_m`` gives its position in ``parent_link``
    and the frame is added to the Pinocchio model.
    """

    side: str  # "left" or "right"
    frame: str
    parent_link: str
    length_m: float  # along the sole's x axis [m]
    width_m: float  # along the sole's y axis [m]
    offset_m: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        if self.side not in ("left", "right"):
            raise InvalidConfigError(f"sole side must be 'left' or 'right', got {self.side!r}", "side")
        _check_names(self, ("frame", "parent_link"), "sole ")
        for name in ("length_m", "width_m"):  # inf built a scene with an infinite sole box
            value = getattr(self, name)
            if not (finite_float(value) is not None and value > 0):
                raise InvalidConfigError(f"sole {name} must be a positive finite number [m], got {value!r}", name)
        offset = self.offset_m
        if offset is not None and not (
            isinstance(offset, tuple | list) and len(offset) == 3 and all(finite_float(x) is not None for x in offset)
        ):
            raise InvalidConfigError(f"sole offset_m must be 3 finite numbers [m] or None, got {offset!r}", "offset_m")
        if offset is not None:  # hashable, as the spec holding it must be
            object.__setattr__(self, "offset_m", tuple(float(x) for x in offset))

    def corners_local(self, shrink_m: float = 0.0) -> tuple[tuple[float, float], ...]:
        """The four corners (x, y) in the sole frame [m], counter-clockwise; ``shrink_m`` [m]
        moves every side that far in."""
        hx, hy = self.length_m / 2 - shrink_m, self.width_m / 2 - shrink_m
        return ((hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy))


@dataclass(frozen=True)
class LegJoints:
    """The pitch (sagittal) and roll (frontal) joints of one leg, by URDF name."""

    hip_pitch: str
    knee_pitch: str
    ankle_pitch: str
    hip_roll: str
    ankle_roll: str

    def __post_init__(self) -> None:
        _check_names(self, tuple(self.__dataclass_fields__), "leg joint ", field="legs")


@dataclass(frozen=True)
class RobotSpec:
    """Everything the library needs to know about one robot.

    Attributes
    ----------
    name:
        Short name used on the command line (``talos``, ``g1``).
    urdf:
        Path of the URDF relative to example-robot-data's ``robots/`` folder; located at run time.
    srdf, srdf_posture:
        Optional SRDF (same root) and the name of the reference configuration used as posture.
    posture:
        (joint name, angle [rad]) pairs; overrides or completes the SRDF posture. Unnamed joints are 0.
    soles:
        Left then right sole.
    torso_link:
        The body that faults push by default, and whose pitch and roll are features.
    legs:
        Left then right leg's pitch and roll joints (features).
    push_links:
        The links the omnidirectional fault protocol pushes besides the torso (the pelvis and one
        link of each arm, say): their thresholds are measured per azimuth.
    sole_friction:
        Friction coefficient of the sole contacts in simulation.
    armature_kgm2:
        Reflected rotor inertia added to every actuated joint, in MuJoCo and Pinocchio alike.
    joint_damping_nms:
        Viscous joint damping [N m s/rad] in simulation (friction of the transmission). The
        URDF's Coulomb friction stays the URDF's (robots.scene).
    pd_kp, pd_kd:
        Joint PD gains [N m/rad], [N m s/rad] of the simple posture holder used by tests and demos.
    imu_frame:
        The frame of the robot's IMU, rigidly attached to the floating base (the root link of the
        URDF); None: the base link's own frame. The scene puts a gyro, an accelerometer and an
        orientation sensor there.
    fall_height_m:
        The robot has fallen once its CoM height is below this [m]: a level of the free descent
        (about half the standing CoM height), above the heights the robot lies or bounces at
        on the floor (measured for Talos). The 0.25 m default is a placeholder: set it per robot.
    """

    name: str
    urdf: str
    soles: tuple[SoleSpec, SoleSpec]
    torso_link: str
    legs: tuple[LegJoints, LegJoints]
    push_links: tuple[str, ...] = ()
    srdf: str | None = None
    srdf_posture: str | None = None
    posture: tuple[tuple[str, float], ...] = ()
    sole_friction: float = 1.0
    armature_kgm2: float = 0.05
    joint_damping_nms: float = 0.5
    pd_kp: float = 600.0
    pd_kd: float = 30.0
    fall_height_m: float = 0.25
    imu_frame: str | None = None

    def __post_init__(self) -> None:
        _check_names(self, ("name", "urdf", "torso_link"))
        _check_names(self, ("srdf", "srdf_posture", "imu_frame"), optional=True)
        # Sequences kept as tuples: the spec is hashable (Pinocchio models are cached on it) and
        # immutable once checked.
        for name, kind in (("soles", SoleSpec), ("legs", LegJoints), ("push_links", str)):
            value = getattr(self, name)
            if not (isinstance(value, tuple | list) and all(isinstance(x, kind) for x in value)):
                raise InvalidConfigError(f"{name} must be a tuple of {kind.__name__}, got {value!r:.80}", name)
            object.__setattr__(self, name, tuple(value))
        if not isinstance(self.posture, tuple | list):
            raise InvalidConfigError(
                f"posture must be a tuple of (joint name, angle) pairs, got {self.posture!r:.80}", "posture"
            )
        if len(self.soles) != 2 or [s.side for s in self.soles] != ["left", "right"]:
            raise InvalidConfigError("soles must be (left, right)", "soles")
        if self.soles[0].frame == self.soles[1].frame:
            raise InvalidConfigError(f"the two soles share the frame {self.soles[0].frame!r}", "soles")
        if len(self.legs) != 2:
            raise InvalidConfigError(f"legs must be (left, right), got {len(self.legs)}", "legs")
        for pair in self.posture:  # a NaN angle made the standing configuration NaN
            if not (
                isinstance(pair, tuple | list)
                and len(pair) == 2
                and isinstance(pair[0], str)
                and finite_float(pair[1]) is not None
            ):
                raise InvalidConfigError(
                    f"posture must be (joint name, finite angle [rad]) pairs, got {pair!r}", "posture"
                )
        object.__setattr__(self, "posture", tuple((str(j), float(a)) for j, a in self.posture))
        # Each number finite and on its side of 0, by its own name (NaN passed "x <= 0"; a NaN
        # armature made every QP fail and the simulation NaN).
        for name, strict in (
            ("sole_friction", True),
            ("pd_kp", True),
            ("armature_kgm2", False),
            ("joint_damping_nms", False),
            ("pd_kd", False),
            ("fall_height_m", False),
        ):
            value = getattr(self, name)
            if not (finite_float(value) is not None and (value > 0 if strict else value >= 0)):
                bound = "positive" if strict else "non-negative"
                raise InvalidConfigError(f"{name} must be a {bound} finite number, got {value!r}", name)
        if (self.srdf is None) != (self.srdf_posture is None):
            raise InvalidConfigError("srdf and srdf_posture go together", "srdf_posture")
        if len(set(self.push_links)) != len(self.push_links):
            raise InvalidConfigError("push_links must not repeat a link", "push_links")

    @property
    def sagittal_joints(self) -> tuple[str, ...]:
        """Hip, knee and ankle pitch joints, left leg then right leg."""
        return tuple(j for leg in self.legs for j in (leg.hip_pitch, leg.knee_pitch, leg.ankle_pitch))

    @property
    def frontal_joints(self) -> tuple[str, ...]:
        """Hip and ankle roll joints, left leg then right leg."""
        return tuple(j for leg in self.legs for j in (leg.hip_roll, leg.ankle_roll))

    @property
    def pushed_links(self) -> tuple[str, ...]:
        """The links the protocol pushes, the torso first (the torso alone when ``push_links`` is
        empty)."""
        return (self.torso_link, *(link for link in self.push_links if link != self.torso_link))


def check_spec(spec: object, field: str = "spec") -> RobotSpec:
    """``spec`` if it is a :class:`RobotSpec`; else an error naming ``field`` (a robot's name
    where its spec belongs read as "'str' object has no attribute 'urdf'")."""
    from robots.errors import InvalidConfigError

    if not isinstance(spec, RobotSpec):
        hint = f": load_spec({spec!r}) gives the spec" if isinstance(spec, str) else ""
        raise InvalidConfigError(f"{field} must be a RobotSpec, got {type(spec).__name__}{hint}", field)
    return spec
