"""The run plot's legend says which run is which."""

from __future__ import annotations

from types import SimpleNamespace

import pytest


@pytest.mark.parametrize(("fallback", "label"), [("none", "no fallback"), ("crouch", "fallback crouch")])
def test_a_panels_own_run_is_labelled_by_its_fallback(fallback: str, label: str) -> None:
    """`simulate --fallback recover --plot` drew its one run labelled "no fallback"."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from safety_monitor.scenarios.plots import _panel

    run = SimpleNamespace(
        robot="talos",
        pushes=(),
        trace={"time_s": [0.0, 1.0], "com_height_m": [0.88, 0.87]},
        fallback=fallback,
        alarm_time_s=None,
        predicted_lead_time_s=None,
        fall_time_s=None,
    )
    figure, ax = plt.subplots()
    _panel(ax, "title", run, ())  # type: ignore[arg-type]
    assert ax.get_legend_handles_labels()[1] == [label]
    plt.close(figure)
