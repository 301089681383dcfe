"""A ScenarioResult made by hand, for tests of what reads one (no simulation)."""

from __future__ import annotations

from safety_monitor.scenarios.scenario import ScenarioResult


def scenario_result(**changes: object) -> ScenarioResult:
    """A quiet run of a 100 N G1 push at 1.5 s, cut at 1.6 s: no fall, no alarm, no fallback, no
    error; ``changes`` replace fields."""
    base: dict[str, object] = dict(
        robot="g1", fault="abrupt", force_n=100.0, direction_deg=0.0, body="torso_link", seed=0, fell=False,
        recovered=True, fault_time_s=1.5, fault_end_s=1.575, fall_time_s=None, alarm_time_s=None,
        alarm_probability=None, alarm_threshold=None, predicted_lead_time_s=None, predicted_interval=None,
        true_lead_time_s=None, response_time_s=None, alarm_source=None, alarm_reason=None, fallback="mine",
        fallback_triggered=False, fallback_time_s=None, ground_contact_time_s=None, ground_contact_body=None,
        impact_torso_speed_mps=None, joint_limit_excess_rad=0.0, joint_limit_excess_joint=None,
        min_com_height_m=0.6, final_com_height_m=0.6, controller_tick_us_p50=1.0, controller_tick_us_p99=1.0,
        monitor_update_us_p50=None, monitor_update_us_p99=None, monitor_status=None, monitor_degraded={},
        solver_failures=0, plugin_errors=0, simulated_s=1.6, wall_s=1.0,
    )  # fmt: skip
    base.update(changes)
    return ScenarioResult(**base)  # type: ignore[arg-type]
