"""The run plot's legend says which run is which; the threshold plot is written whole or not at all."""

from __future__ import annotations

from pathlib import Path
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
        fallback_time_s=None,
        alarm_source=None,
    )
    figure, ax = plt.subplots()
    _panel(ax, "title", run, ())  # type: ignore[arg-type]
    assert ax.get_legend_handles_labels()[1] == [label]
    plt.close(figure)


def test_a_fallback_engaged_by_the_reflex_is_drawn_and_named() -> None:
    """`simulate --fallback step --plot` drew the monitor's alarm (1.726 s on a G1 push) but not the
    step's engagement by the capture-point reflex (1.688 s): the plot showed a step that began
    before any alarm."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from safety_monitor.scenarios.plots import _panel

    run = SimpleNamespace(
        robot="g1",
        pushes=(),
        trace={"time_s": [0.0, 2.0], "com_height_m": [0.67, 0.66]},
        fallback="step",
        alarm_time_s=1.726,
        predicted_lead_time_s=None,
        fall_time_s=None,
        fallback_time_s=1.688,
        alarm_source="capture-point-reflex",
    )
    figure, ax = plt.subplots()
    _panel(ax, "title", run, ())  # type: ignore[arg-type]
    labels = ax.get_legend_handles_labels()[1]
    assert labels == ["fallback step", "alarm", "step engaged by capture-point-reflex"]
    assert [line.get_xdata()[0] for line in ax.get_lines()[2:4]] == [1.726, 1.688]
    plt.close(figure)


def test_a_threshold_plot_that_fails_to_write_leaves_no_file_and_no_open_figure(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A full disk while saving left ``.NAME.tmp.png`` in the folder and the figure open."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.figure
    import matplotlib.pyplot as plt

    from safety_monitor.scenarios.threshold_plot import threshold_polar

    def full_disk(self: object, fname: object, *args: object, **kwargs: object) -> None:
        Path(str(fname)).write_bytes(b"\x89PNG partial")
        raise OSError(28, "No space left on device")

    plt.close("all")
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", full_disk)
    with pytest.raises(OSError, match="No space"):
        threshold_polar("talos", tmp_path / "thresholds.png")
    assert list(tmp_path.iterdir()) == [] and plt.get_fignums() == []
    monkeypatch.undo()
    threshold_polar("talos", tmp_path / "thresholds.png")
    assert (tmp_path / "thresholds.png").read_bytes()[:4] == b"\x89PNG" and plt.get_fignums() == []
