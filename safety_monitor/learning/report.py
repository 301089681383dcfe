"""The evaluation report of a model: ``report.md`` (tables), ``report.json``, and ``figure.png``
like the paper's Fig. 5 (CoM height of several unsafe trajectories, the alarm marked, predicted
vs true lead time)."""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from models.features import FEATURE_SETS
from robots import load_spec
from safety_monitor.data.dataset import Dataset
from safety_monitor.learning.evaluate import predict_lead_time
from safety_monitor.learning.metrics import first_alarms
from safety_monitor.learning.windows import episodes_from, make_windows
from safety_monitor.runtime.numpy_cnn import fault_probability
from safety_monitor.runtime.predictor import FallPredictor
from safety_monitor.runtime.predictor_files import replace_files, with_metrics


def _s(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


def figure(model: FallPredictor, dataset: Dataset, path: Path, count: int = 5) -> Path:
    """CoM height vs time of ``count`` unsafe test trajectories with the alarm and lead times; of
    the training set's falls where the model held none out (``test_count`` 0), titled so."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    test = set(model.training.get("test_episode_indices", []))  # type: ignore[call-overload]
    features = FEATURE_SETS[model.feature_set]
    clf = [e for e in episodes_from(dataset, features.classifier) if e.fell and (not test or e.index in test)]
    lead = {e.index: e for e in episodes_from(dataset, features.lead_time)}
    kinds: dict[str, list[Any]] = {}
    for e in clf:
        kinds.setdefault(e.fault_type, []).append(e)
    chosen: list[Any] = []
    while len(chosen) < count and any(kinds.values()):
        for k in sorted(kinds):
            if kinds[k] and len(chosen) < count:
                chosen.append(kinds[k].pop(0))
    fig, (ax, notes) = plt.subplots(2, 1, figsize=(8, 5.5), height_ratios=[3.2, 1])
    rows = []
    for n, e in enumerate(chosen):
        w = make_windows(
            [e], from_fault=True, subtract_initial=model.subtract_initial, frame=model.classifier_dcm_frame
        )
        probability = fault_probability(model.classifier, model.classifier_scaler.transform(w.x))
        (alarm,) = first_alarms(probability, w.end_time_s, w.episode, 1, model.threshold)
        keep = e.time_s >= e.fault_time_s - 0.5
        (line,) = ax.plot(e.time_s[keep] - e.fault_time_s, e.com_height_m[keep], label=f"traj {n + 1} ({e.fault_type})")
        predicted = true = None
        if alarm is not None and e.fall_time_s is not None:
            lw = make_windows(
                [lead[e.index]],
                from_fault=True,
                subtract_initial=model.subtract_initial,
                frame=model.lead_time_dcm_frame,
            )
            row = np.flatnonzero(np.abs(lw.end_time_s - alarm) < 1e-6)
            _, lt = predict_lead_time(model, model.lead_time_scaler.transform(lw.x[row]))
            predicted, true = float(lt[0]), e.fall_time_s - alarm
            height = float(np.interp(alarm, e.time_s, e.com_height_m))
            ax.plot(
                alarm - e.fault_time_s,
                height,
                "*",
                color=line.get_color(),
                markersize=14,
                markeredgecolor="k",
            )
        rows.append((n + 1, e.fault_type, true, predicted, None if alarm is None else alarm - e.recorded_fault_time_s))
    ax.axvline(0.0, color="grey", linestyle=":", label="fault onset")
    fall_height = load_spec(model.robot).fall_height_m
    ax.axhline(fall_height, color="black", linewidth=0.8, linestyle="--", label=f"fall: CoM < {fall_height:.2f} m")
    ax.set_xlabel("time since fault onset [s]")
    ax.set_ylabel("CoM height [m]")
    which = "test trajectories" if test else "training trajectories (none held out)"
    ax.set_title(f"{model.robot}: unsafe {which}, alarms (stars) at threshold {model.threshold:.3f}")
    ax.legend(fontsize=8, loc="lower left")
    text = "\n".join(
        f"traj {n}: {kind}, LT true {_s(t)} s, predicted {_s(p)} s, RT {_s(r)} s" for n, kind, t, p, r in rows
    )
    notes.axis("off")
    notes.text(0.0, 1.0, text, transform=notes.transAxes, fontsize=8, ha="left", va="top", family="monospace")
    fig.tight_layout()
    png = io.BytesIO()  # made whole before the file is replaced: a failed write leaves the one there
    try:
        fig.savefig(png, dpi=110, format="png")
    finally:
        plt.close(fig)
    replace_files(path.parent, {path.name: png.getvalue()}, field="figure")
    return path


def write_report(directory: Path, report: dict[str, dict[str, Any]], markdown: str, header: str) -> None:
    """report.json and report.md (``header``, then ``markdown``), both or neither (replace_files)."""
    replace_files(directory, _report_files(report, markdown, header), field="report")


def _report_files(report: dict[str, dict[str, Any]], markdown: str, header: str) -> dict[str, bytes]:
    return {"report.json": json.dumps(report, indent=1).encode(), "report.md": (header + "\n" + markdown).encode()}


REMADE = "Tables made again"  # the line a rewritten report's header gains (one, the latest)


def rewrite_report(
    directory: Path, report: dict[str, dict[str, Any]], markdown: str, command: str, header_if_none: str
) -> None:
    """Replace the report of the model saved in ``directory`` by ``report`` and its ``markdown``
    tables: report.md, report.json and the ``metrics`` of model.json, whose every other byte of
    content (format, record, the weights' digest) stays as it is; weights.npz and figure.png are
    not touched. The report's header (how the model was made; ``header_if_none`` where there is no
    report.md) is kept, with one line naming ``command``. Every file is made in memory first and
    written with the others or not at all, model.json last (:func:`replace_files`)."""

    old = directory / "report.md"
    kept = old.read_text() if old.exists() else header_if_none
    for end in ("Table I - ", "Not evaluated"):  # the tables start there (train, calibrate)
        if end in kept:
            kept = kept[: kept.index(end)]
    lines = [line for line in kept.rstrip().splitlines() if not line.startswith(REMADE)]
    while lines and not lines[-1].strip():
        lines.pop()
    header = "\n".join(lines) + f"\n\n{REMADE} by `{command}` (the model unchanged).\n"
    model_json = with_metrics(directory, report)
    replace_files(directory, {**_report_files(report, markdown, header), "model.json": model_json}, field="report")
