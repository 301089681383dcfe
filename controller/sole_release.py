"""A plugin that takes a lifted sole out of the standing QP's contacts and puts it back on landing.

The standing QP holds both soles as contacts. A push that rocks the robot onto one foot unloads the
other, and the QP, which does not measure, goes on putting weight on it: the torques meant to bear
that force, with no ground under the sole to bear it, swing the leg up (a Talos foot flung 0.86 m
in 0.3 s, docs/experiments.md "The standing controller's phantom sole"). :class:`SoleRelease`
reads the measured sole loads each tick and releases a sole that has carried less than
``unloaded_fraction`` of the robot's weight for ``release_s`` while the other bears weight, once
its lowest corner is ``lifted_m`` off the ground
(:meth:`~controller.standing_qp.StandingQP.release_sole`: the foot is put back down where it
was), and restores it once it carries ``loaded_fraction`` again or is back within ``landed_m`` of
the ground. A sole unloaded but still on the ground stays a contact: the ground is there to give
the force the QP asks of it, and a G1 rocked onto one foot by a survivable push fell when the
QP stopped using the other (3 of 40 episodes, docs/experiments.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controller.config_checks import check_field_types, check_non_negative
from controller.plugins import Tick
from controller.standing_qp import StandingQP
from models.capture_point import GRAVITY_MPS2
from robots.errors import InvalidConfigError
from robots.pinocchio_model import robot_mass_kg


@dataclass(frozen=True)
class SoleReleaseConfig:
    """When a sole is released and restored.

    unloaded_fraction: a sole carrying less than this fraction of the robot's weight is unloaded;
    release_s: unloaded this long, the other sole bearing weight, it is released [s];
    lifted_m: released only once its lowest corner is this high over the other sole's [m];
    loaded_fraction: a released sole carrying more than this fraction is restored (above
        ``unloaded_fraction``: a sole at the edge does not switch every tick);
    landed_m: a released sole whose lowest corner is back within this height of the other sole's
        is restored [m] (under ``lifted_m``, for the same reason);
    recheck_s: how often, at most, a sole's height is worked out while a switch waits on it [s]:
        0, every tick (the data sets were made so); the kinematics cost 20-50 us a tick, and a
        G1 sole stayed unloaded on the ground for a second after a survivable push.
    """

    unloaded_fraction: float = 0.02
    release_s: float = 0.01
    lifted_m: float = 0.005
    loaded_fraction: float = 0.1
    landed_m: float = 0.002
    recheck_s: float = 0.0

    def __post_init__(self) -> None:
        check_field_types(self)
        for name in ("unloaded_fraction", "loaded_fraction", "lifted_m", "landed_m", "release_s", "recheck_s"):
            object.__setattr__(self, name, float(getattr(self, name)))  # NumPy floats as Python's
        if not 0 < self.unloaded_fraction < 1:
            raise InvalidConfigError(
                f"unloaded_fraction must be in (0, 1), got {self.unloaded_fraction:g}", "unloaded_fraction"
            )
        if not self.unloaded_fraction < self.loaded_fraction < 1:
            raise InvalidConfigError(
                f"loaded_fraction must be in (unloaded_fraction {self.unloaded_fraction:g}, 1), got "
                f"{self.loaded_fraction:g}",
                "loaded_fraction",
            )
        # Finite already (check_field_types).
        if not self.lifted_m > 0:
            raise InvalidConfigError(f"lifted_m must be positive [m], got {self.lifted_m:g}", "lifted_m")
        if not 0 <= self.landed_m < self.lifted_m:
            raise InvalidConfigError(
                f"landed_m must be in [0, lifted_m {self.lifted_m:g}) [m], got {self.landed_m:g}", "landed_m"
            )
        check_non_negative(self, ("recheck_s", "release_s"))


class SoleRelease:
    """Loop plugin: releases and restores ``controller``'s soles from the measured loads.

    ``releases`` and ``restores`` count this plugin's switches since construction (a reset of
    the controller restores its soles uncounted: ``controller.released`` says which are
    released); ``skipped`` the ticks whose loads could not be read (``last_error`` says why)
    or whose configuration was not finite when it was needed (a sole's height; judged again on
    the next tick). Give it the loop's own controller, one per
    controller (the loop refuses another controller's and a second one); it sets that
    controller's single-support workspaces up when built (setting ``controller.solver`` later
    drops them: the first tick after a release then sets its workspace up).
    """

    name = "sole release"

    def __init__(self, controller: StandingQP, config: SoleReleaseConfig | None = None) -> None:
        if not isinstance(controller, StandingQP):
            raise InvalidConfigError(f"controller must be a StandingQP, got {type(controller).__name__}", "controller")
        if config is not None and not isinstance(config, SoleReleaseConfig):
            raise InvalidConfigError(f"config must be a SoleReleaseConfig, got {type(config).__name__}", "config")
        self.controller = controller
        self.spec = controller.spec
        self.config = config or SoleReleaseConfig()
        weight_n = robot_mass_kg(controller.spec) * GRAVITY_MPS2
        self._unloaded_n = self.config.unloaded_fraction * weight_n
        self._loaded_n = self.config.loaded_fraction * weight_n
        self._order = [sole.frame for sole in controller.spec.soles]  # the measured wrenches' order
        self._since: dict[str, float] = {}  # since when each sole in contact has been unloaded [s]
        self._next_height_s: dict[str, float] = {}  # when each sole's height is next worked out [s]
        self.releases = 0
        self.restores = 0
        self.skipped = 0
        self.last_error: str | None = None
        controller.warm_up_releases()

    def reset(self) -> None:
        """A new episode (the loop's reset has restored the soles through the controller's)."""
        self._since.clear()
        self._next_height_s.clear()

    def on_tick(self, tick: Tick) -> None:
        """The loop's call: :meth:`follow` while the loop's controller commands, nothing once a
        fallback does (the loop hands back only on a reset, which restores the soles): that
        controller then computes nothing, and its contact set is left as it is. Followed through
        a step, its kinematics and rebuilds took up to 0.86 ms of G1's swing ticks, of which
        the step's own command took 0.4 ms."""
        if tick.fallback is None:
            self.follow(tick)

    def follow(self, tick: Tick) -> None:
        """Release and restore the controller's soles from this tick's loads, whoever commands
        (a fallback whose own QP it follows calls this from its command)."""
        loads = self._loads(tick)
        if loads is None:
            return
        controller, c = self.controller, self.config
        for k, name in enumerate(self._order):
            load = loads[k]
            if name in controller.released:
                if load > self._loaded_n or (
                    self._height_due(name, tick) and controller.sole_clearance_m(name, tick.q) < c.landed_m
                ):
                    if not self._finite(tick.q):
                        return
                    controller.restore_sole(name, tick.q)
                    self._next_height_s.pop(name, None)
                    self.restores += 1
                continue
            if self._unloaded_beside_loaded(k, loads):
                since = self._since.setdefault(name, tick.time_s)
                # The kinematics only for a sole unloaded long enough, every recheck_s at most.
                if (
                    tick.time_s - since >= c.release_s - 1e-9
                    and self._height_due(name, tick)
                    and controller.sole_clearance_m(name, tick.q) > c.lifted_m
                ):
                    controller.release_sole(name, tick.q)
                    self._since.pop(name)
                    self._next_height_s.pop(name, None)
                    self.releases += 1
            else:
                self._since.pop(name, None)
                self._next_height_s.pop(name, None)

    def release_lifted(self, tick: Tick) -> None:
        """Release at once, without waiting ``release_s``, a sole that is unloaded and lifted on
        this tick (the other bearing weight): for a controller that takes over from another
        whose QP had already released it (the recover fallback's, on engaging)."""
        loads = self._loads(tick)
        if loads is None:
            return
        controller, c = self.controller, self.config
        for k, name in enumerate(self._order):
            if (
                self._unloaded_beside_loaded(k, loads)
                and self._finite(tick.q)
                and controller.sole_clearance_m(name, tick.q) > c.lifted_m
            ):
                controller.release_sole(name, tick.q)
                self.releases += 1

    def _unloaded_beside_loaded(self, k: int, loads: list[float]) -> bool:
        """Whether sole ``k`` may be released on its loads: unloaded, the other bearing weight,
        no sole released yet (the last one is kept)."""
        return not self.controller.released and loads[k] < self._unloaded_n and loads[1 - k] >= self._loaded_n

    def _height_due(self, name: str, tick: Tick) -> bool:
        """Whether sole ``name``'s height is to be worked out on this tick (and tick.q can be)."""
        if tick.time_s < self._next_height_s.get(name, -math.inf) - 1e-9 or not self._finite(tick.q):
            return False
        self._next_height_s[name] = tick.time_s + self.config.recheck_s
        return True

    def _loads(self, tick: Tick) -> list[float] | None:
        """The tick's two sole loads [N], or None (counted in ``skipped``, the reason kept in
        ``last_error``) when they cannot be read: inside the recover fallback's command a raise
        would cost the tick its command."""
        try:
            loads = np.asarray(tick.sole_normal_forces(), dtype=float)
        except Exception as exc:
            self.skipped += 1
            self.last_error = f"{type(exc).__name__}: {exc}"
            return None
        if loads.shape != (2,):
            self.skipped += 1
            self.last_error = f"sole loads of shape {loads.shape}, not (2,)"
            return None
        return loads.tolist()

    def _finite(self, q: np.ndarray) -> bool:
        """Whether ``q`` can be given the kinematics (a NaN reading is skipped, not raised: the
        plugin runs inside the loop and the recover fallback)."""
        if np.isfinite(q).all():
            return True
        self.skipped += 1
        return False
