"""The ``safety-monitor`` command line."""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import math
import os
import sys
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

# Headless Linux: MuJoCo's offscreen renderer (``--video``) needs a software GL context, chosen when
# mujoco is first imported.
if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
    os.environ.setdefault("MUJOCO_GL", "egl")

from controller.fallbacks import FALLBACKS
from models.dcm_frame import FRAMES
from models.features import FEATURE_SETS
from robots import ROBOTS, SafetyMonitorError, load_spec
from safety_monitor.arguments import int_at_least
from safety_monitor.data.protocol import FAULT_TYPES
from safety_monitor.scenarios.fallback_study import TRIGGERS

if TYPE_CHECKING:
    from safety_monitor.data.dataset import Dataset
    from safety_monitor.runtime.predictor import FallPredictor


def _table(rows: list[tuple[str, str]]) -> None:
    width = max(len(k) for k, _ in rows)
    for key, value in rows:
        print(f"{key:<{width}}  {value}")


def _stand(args: argparse.Namespace) -> int:
    from safety_monitor.scenarios.stand import stand

    s = stand(load_spec(args.robot), duration_s=args.duration, push_force_n=args.push)
    if args.json:
        print(json.dumps(asdict(s)))
        return 0
    _table(
        [
            ("robot", s.robot),
            ("mass [kg]", f"{s.mass_kg:.2f}"),
            ("duration [s]", f"{s.duration_s:.1f}"),
            ("push (0.075 s, forward) [N]", f"{s.push_force_n:.0f} at {s.push_time_s:.2f} s"),
            ("fell", str(s.fell)),
            ("CoM height over mid-sole [m]", f"{s.com_height_m:.4f}"),
            ("CoM horizontal drift [m]", f"{s.com_drift_m:.4f}"),
            ("max |ZMP - CoM projection| before push [m]", f"{s.zmp_com_distance_max_m:.4f}"),
            ("min ZMP margin to support edge [m]", f"{s.zmp_margin_min_m:.4f}"),
            ("min capture-point margin [m]", f"{s.capture_point_margin_min_m:.4f}"),
            ("support polygon area [m^2]", f"{s.support_area_m2:.4f}"),
            ("sole normal forces L/R [N]", "{:.1f} / {:.1f}".format(*s.sole_normal_forces_n)),
            (
                "controller tick p50 / p99 [us]",
                f"{s.controller_tick_us_p50:.0f} / {s.controller_tick_us_p99:.0f}",
            ),
            ("solver failures", str(s.solver_failures)),
        ]
    )
    return 0


def _model_arg(robot: str, value: str | None, state: str = "true") -> str | None:
    """--model: a directory, ``none``, or (default) the robot's shipped model for ``state`` when
    there is one (``<robot>-estimated`` on the estimate where one is shipped; none is today)."""
    from safety_monitor.pretrained import default_predictor

    if value == "none":
        return None
    if value is not None:
        return value
    shipped = default_predictor(robot, state)
    return None if shipped is None else str(shipped)


def _max_severity(value: float) -> float:
    """--max-severity: the would-fall pushes run from 1.05x the threshold up to it."""
    if not (value >= 1.05 and math.isfinite(value)):
        raise SafetyMonitorError(
            f"--max-severity must be a finite number of at least 1.05 (would-fall pushes start there), got {value:g}",
            "max_severity",
        )
    return value


def _required_model(robot: str, value: str | None, state: str = "true", needs: str = "runs the monitor") -> str:
    """--model for a command that needs one (``needs``: what for, in the refusal of none): an
    unknown robot, ``none`` or a robot without a shipped model refused, each for what it is."""
    load_spec(robot)  # an unknown robot: named with the known ones
    if value == "none":
        raise SafetyMonitorError(f"this command {needs}: give a model directory, not none", "model")
    model = _model_arg(robot, value, state)
    if model is None:
        raise SafetyMonitorError(f"no shipped model for {robot!r}: give --model DIR", "model")
    return model


def _simulate(args: argparse.Namespace) -> int:
    from safety_monitor.scenarios.scenario import Scenario, run_scenario

    model = _model_arg(args.robot, args.model, args.state)
    if model is None:
        # Options of the monitor, with no monitor to take them: refused, not silently dropped.
        for option, given in (
            ("--threshold", args.threshold is not None),
            ("--alarm-fpr", args.alarm_fpr is not None),
            ("--capture-point-rule", args.capture_point_rule),
            ("--monitor process", args.monitor == "process"),
        ):
            if given:
                raise SafetyMonitorError(f"{option} sets the monitor, and there is none (--model none)", "model")
        if args.fallback != "none" and args.reflex != "on":  # auto adds the reflex beside a monitor only
            raise SafetyMonitorError(
                f"--fallback {args.fallback} needs a trigger, and --model none runs no monitor: give a model, or "
                "--reflex on (the capture-point reflex alone)",
                "fallback",
            )
    scenario = Scenario(
        args.robot,
        args.fault,
        args.force,
        direction_deg=args.direction,
        body=args.body,
        seed=args.seed,
        first_force_n=args.first_force,
        duration_s=args.duration,
        state=args.state,
    )
    fallback = None if args.fallback == "none" else args.fallback
    _check_output(args.plot, "plot", ".png")
    _check_output(args.video, "video", ".mp4")
    if args.video is not None:
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise SafetyMonitorError(
                "--video needs imageio-ffmpeg: pip install 'safety-monitor[video]'", "video"
            ) from None
        from safety_monitor.scenarios.video import check_offscreen

        check_offscreen()  # before the run, not after it
    from safety_monitor.runtime.verdict import MonitorConfig

    result = run_scenario(
        scenario,
        model=model,
        fallback=fallback,
        solver=args.solver,
        video=args.video,
        monitor_kind=args.monitor,
        monitor_config=MonitorConfig(
            threshold=args.threshold, alarm_fpr=args.alarm_fpr, capture_point_rule=args.capture_point_rule
        ),
        reflex={"auto": None, "on": True, "off": False}[args.reflex],
    )
    if args.plot:
        from safety_monitor.scenarios.plots import plot_runs

        plot_runs([(f"{result.fault} {result.force_n:.0f} N, fallback {result.fallback}", result, ())], args.plot)
    if args.json:
        print(json.dumps(result.to_json()))
        return 0

    def seconds(value: float | None) -> str:
        return "-" if value is None else f"{value:.3f} s"

    rows = [
        ("robot", result.robot),
        ("fault", f"{result.fault} {result.force_n:.1f} N at {result.direction_deg:.0f} deg on {result.body}"),
        ("fault window [s]", f"{result.fault_time_s:.3f} - {result.fault_end_s:.3f}"),
        ("fell", f"{result.fell} (fall at {seconds(result.fall_time_s)})"),
        ("recovered", str(result.recovered)),
        ("state", result.state),
    ]
    if result.undecided:
        rows.insert(
            4,
            (
                "outcome",
                "undecided: the run ended at --duration with the robot still moving or going down (lengthen it)",
            ),
        )
    if result.base_velocity_error_rms_mps is not None and result.com_velocity_error_rms_mps is not None:
        rows.append(
            (
                "estimate RMS error: base / CoM velocity [m/s]",
                f"{result.base_velocity_error_rms_mps:.4f} / {result.com_velocity_error_rms_mps:.4f}",
            )
        )
    if model is not None:
        rows += [
            (
                "monitor alarm",
                seconds(result.alarm_time_s) + (f" ({result.alarm_reason})" if result.alarm_reason else ""),
            ),
            (
                "alarm probability / threshold",
                f"{'-' if result.alarm_probability is None else f'{result.alarm_probability:.4f}'} / "
                f"{'-' if result.alarm_threshold is None else f'{result.alarm_threshold:.4f}'}",
            ),
            (
                "lead time predicted / true",
                f"{seconds(result.predicted_lead_time_s)} / {seconds(result.true_lead_time_s)}",
            ),
            (
                "monitor per tick p50 / p99 [us]",
                f"{result.monitor_update_us_p50:.0f} / {result.monitor_update_us_p99:.0f}",
            ),
        ]
    if result.fallback != "none":  # with --model none too: the reflex or a plugin triggers it
        rows.append(
            (
                "fallback",
                f"{result.fallback} (triggered: {result.fallback_triggered}"
                + (
                    f", by {result.alarm_source}, engaged at {seconds(result.fallback_time_s)})"
                    if result.fallback_triggered
                    else ")"
                ),
            )
        )
    if result.impact_torso_speed_mps is not None:
        rows.append(
            (
                "first non-foot ground contact",
                f"{result.ground_contact_body} at {seconds(result.ground_contact_time_s)}, "
                f"torso {result.impact_torso_speed_mps:.2f} m/s",
            )
        )
    rows += [
        (
            "controller tick p50 / p99 [us]",
            f"{result.controller_tick_us_p50:.0f} / {result.controller_tick_us_p99:.0f}",
        ),
        ("solver failures", str(result.solver_failures)),
    ]
    _table(rows)
    return 0


def _demo(args: argparse.Namespace) -> int:
    import time

    from safety_monitor.scenarios.demo import demo_table, plot_demo, run_demo

    model = _required_model(args.robot, args.model, args.state)
    _check_output(args.plot, "plot", ".png")
    t0 = time.perf_counter()
    fallbacks = tuple(args.fallback or ("recover", "step"))
    rows = run_demo(
        model, robot=args.robot, fallbacks=fallbacks, seed=args.seed, workers=args.workers, state=args.state
    )
    print(demo_table(rows))
    path = plot_demo(rows, args.plot)
    print(f"\nplot: {path}; {time.perf_counter() - t0:.0f} s")
    return 0


def _fallbacks(args: argparse.Namespace) -> int:
    from safety_monitor.scenarios.fallback_study import FallbackStudy, run_study, study_rows, summarise_study

    _check_output(args.runs, "runs")
    model = _required_model(args.robot, args.model, args.state)
    study = FallbackStudy(
        robot=args.robot,
        model=model,
        fallbacks=tuple(args.fallback or FALLBACKS),
        faults=tuple(args.fault or ("abrupt", "incipient")),
        count=args.count,
        seed=args.seed,
        trigger=args.trigger,
        threshold=args.threshold,
        directions=args.directions,
        unsafe_severity=(1.05, _max_severity(args.max_severity)),
        state=args.state,
    )
    runs = run_study(study, workers=args.workers, progress=not args.quiet)
    summary = summarise_study(runs)
    if args.runs is not None:
        from safety_monitor.atomic_write import write_atomic_bytes

        lines = "".join(json.dumps(row) + "\n" for row in study_rows(study, runs))
        write_atomic_bytes(Path(args.runs), lines.encode())
    if args.json:
        print(json.dumps({"study": asdict(study), **summary}))  # what was run, then its figures
        return 0
    print(fallback_table(summary, study.fallbacks))
    return 0


def fallback_table(summary: dict[str, object], fallbacks: tuple[str, ...]) -> str:
    """Markdown: per fault group, would-fall/safe counts, recovery rate and impact per fallback."""

    def num(value: object, fmt: str) -> str:
        return "-" if value is None else format(value, fmt)

    lines = [
        "| pushes | would fall | alarmed before fall | false triggers (safe) | fallback | recovered "
        "| engaged on safe | safe pushes fallen | impact torso speed mean / max [m/s] "
        "| past a joint limit, standing runs [rad] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for group, entry in summary.items():
        if not isinstance(entry, dict):
            continue
        for name in ("none", *fallbacks):
            f = entry[name]
            mean, peak = f["impact_torso_speed_mean_mps"], f["impact_torso_speed_max_mps"]
            impact = "(no impact)" if mean is None else f"{num(mean, '.2f')} / {num(peak, '.2f')}"
            # Undecided runs without a fallback (rare: the runner runs on while the robot goes
            # down) are in neither count; said where there are some.
            pushes = f"{group} ({entry['undecided']} undecided)" if entry.get("undecided") else group
            lines.append(
                f"| {pushes} | {entry['would_fall']} | {entry['alarmed_before_fall']} | "
                f"{entry['false_triggers']} / {entry['safe']} | {name} | "
                f"{f['recovered']} ({num(f['recovery_rate'], '.2f')}) | "
                f"{f['engaged_on_safe']} | {f['safe_pushes_fallen']} | "
                f"{impact} | "
                f"{num(f['joint_limit_excess_standing_max_rad'], '.3f')} |"
            )
    return "\n".join(lines)


def _export(args: argparse.Namespace) -> int:
    from safety_monitor.learning.onnx_export import export_onnx

    robot = args.robot or "talos"
    model = _required_model(robot, args.model, needs="exports a model")
    if args.model is not None and args.robot is not None:
        from safety_monitor.runtime.predictor_files import load_predictor

        load_predictor(model, robot=args.robot)  # another robot's model than the one asked for: refused
    for path in export_onnx(model, args.onnx):
        print(path)
    return 0


def _thresholds(args: argparse.Namespace) -> int:
    from safety_monitor.scenarios.thresholds import calibration_literal, threshold_map

    spec = load_spec(args.robot)
    if args.plot_recorded:
        from safety_monitor.scenarios.threshold_plot import threshold_polar

        # No simulation runs: an option of one was taken and ignored.
        given = [
            flag
            for flag, value, default in (
                ("--tolerance", args.tolerance, 0.02),
                ("--azimuths", args.azimuths, 8),
                ("--link", args.link, None),
                ("--fault", args.fault, None),
                ("--state", args.state, "true"),
                ("--workers", args.workers, 1),
                ("--json", args.json, False),
                ("--python", args.python, False),
            )
            if value != default
        ]
        if given:
            raise SafetyMonitorError(
                f"--plot-recorded plots the recorded thresholds and simulates nothing: {given[0]} has no use with it",
                "plot-recorded",
            )
        _check_output(args.plot_recorded, "plot-recorded", ".png")
        print(threshold_polar(spec.name, args.plot_recorded))
        return 0
    if args.json and args.python:
        raise SafetyMonitorError("--json and --python each print the whole result: give one", "python")
    for flag, given in (("link", args.link), ("fault", args.fault)):
        repeated = sorted({x for x in given or () if (given or []).count(x) > 1})
        if repeated:  # each sweep ran as many times, its rows written as often
            raise SafetyMonitorError(f"--{flag} {repeated[0]} is given twice", flag)
    links = tuple(args.link) if args.link else None
    thresholds = []
    rows = threshold_map(
        spec,
        args.azimuths,
        links,
        faults=tuple(args.fault or ("abrupt", "incipient")),
        tolerance=args.tolerance,
        workers=args.workers,
        progress=not args.quiet,
        state=args.state,
    )
    first = next(rows, None)  # (bad options were refused by threshold_map, before any simulation)
    if not args.json and not args.python:
        print(f"{'fault':<10} {'link':<18} {'azimuth':>7} {'stood [N]':>10} {'fell [N]':>9} {'runs':>5}")
    for t in () if first is None else itertools.chain((first,), rows):  # each row as it is measured
        thresholds.append(t)
        if not args.json and not args.python:
            print(
                f"{t.fault:<10} {t.body or spec.torso_link:<18} {t.direction_deg:>7.0f} {t.survived_n:>10.1f} "
                f"{t.fell_n:>9.1f} {t.simulations:>5}",
                flush=True,
            )
    if args.json:
        print(json.dumps([asdict(t) | {"threshold_n": t.threshold_n} for t in thresholds]))
    elif args.python:
        given = [f"--link {link}" for link in args.link or ()] + [f"--fault {f}" for f in args.fault or ()]
        if args.tolerance != 0.02:
            given.append(f"--tolerance {args.tolerance:g}")
        if args.state != "true":
            given.append(f"--state {args.state}")
        command = " ".join(
            ["safety-monitor thresholds", f"--robot {args.robot}", f"--azimuths {args.azimuths}", *given, "--python"]
        )
        print(calibration_literal(spec.name, thresholds, command))
    return 0


def _generate(args: argparse.Namespace) -> int:
    from pathlib import Path

    from safety_monitor.data.generate import GenerationRequest, generate, parse_counts

    request = GenerationRequest(
        robot=args.robot,
        counts=parse_counts(args.count),
        out=Path(args.out),
        seed=args.seed,
        domain=args.domain,
        shard_size=args.shard_size,
        directions=args.directions,
        state=args.state,
        protocol_overrides={"sole_release": False} if args.no_sole_release else {},
    )
    summary = generate(
        request, workers=args.workers, executor=args.executor, address=args.address, progress=not args.quiet
    )
    if args.json:
        print(json.dumps(asdict(summary)))
        return 0
    print(f"{'fault type':<14} {'trajectories':>12} {'fell':>7}")
    for kind, row in summary.by_fault_type.items():
        print(f"{kind:<14} {int(row['trajectories']):>12} {row['fall_fraction']:>7.1%}")
    print(
        f"{summary.episodes} trajectories in {summary.out}; {summary.shards_simulated} shards simulated, "
        f"{summary.shards_skipped} already there"
        + (f" ({summary.shards_replaced} corrupt or modified, simulated again)" if summary.shards_replaced else "")
        + f"; wall time {summary.wall_s:.0f} s"
    )
    return 0


def _set_names(paths: list[str]) -> list[tuple[str, str]]:
    """(name, path) of each data set given: its folder's name, or the path as given where two
    folders share a name (a/test and b/test); one folder given twice is refused."""
    resolved = [Path(p).resolve() for p in paths]
    for k, r in enumerate(resolved):
        if r in resolved[:k]:
            raise SafetyMonitorError(f"data set {paths[k]} is given twice", "data")
    names = [Path(p).name for p in paths]
    return [(n if names.count(n) == 1 else str(p), str(p)) for n, p in zip(names, paths, strict=True)]


def _refuse_test_sets(calibration: list[tuple[str, Dataset]], tests: list[tuple[str, Dataset]], field: str) -> None:
    """A calibration set that is also a test set would give that test FPR 0 by construction."""
    from robots.errors import InvalidConfigError
    from safety_monitor.learning.train import fingerprint

    test_prints = {fingerprint(d) for _, d in tests}
    for name, cal in calibration:
        if fingerprint(cal) in test_prints:
            raise InvalidConfigError(f"calibration set {name} is also a test set", field)


def _refuse_kept_classifiers_sets(
    kept: FallPredictor, tests: list[tuple[str, Dataset]], what: str = "the kept classifier"
) -> None:
    """A test set that the kept classifier (``what``: or the model to fine-tune) was trained or
    calibrated on, here or in a model it was kept or fine-tuned from, tests nothing about its alarm."""
    from safety_monitor.learning.train import classifier_lineage, fingerprint

    seen = set().union(*({s.dataset_fingerprint, *s.calibration_fingerprints} for s in classifier_lineage(kept)))
    for name, test in tests:
        if fingerprint(test) in seen:
            raise SafetyMonitorError(f"test set {name} is one {what} was trained or calibrated on", "test")


def _refuse_what_calibrated_it(
    model: FallPredictor, datasets: list[tuple[str, Dataset]], flag: str, field: str
) -> None:
    """A model's own report shows no set its threshold was raised by (a false-alarm rate of 0 by
    construction), nor one a classifier it kept, or a model it was fine-tuned from, was trained or
    calibrated on (``flag``, ``field``: the option and field named in the refusal)."""
    from safety_monitor.learning.train import classifier_lineage, fingerprint

    lineage = classifier_lineage(model)
    seen = set().union(*(s.calibration_fingerprints for s in lineage), (s.dataset_fingerprint for s in lineage[1:]))
    seen.discard(model.dataset_fingerprint)  # its own training set gives the split it (and a kept one) held out
    for name, dataset in datasets:
        if fingerprint(dataset) in seen:
            raise SafetyMonitorError(
                f"{flag}: {name} calibrated the model's threshold (or trained or calibrated the "
                "classifier it kept or the model it was fine-tuned from); its false-alarm rate in the report "
                "would be 0 by construction",
                field,
            )


def _command_line() -> str | None:
    """The command as typed, when it came through the ``safety-monitor`` entry point."""
    return " ".join(["safety-monitor", *sys.argv[1:]]) if sys.argv[0].endswith("safety-monitor") else None


def _host_words(host: object) -> str:
    """The training host in the report's first line: a model's figures are remade exactly only there."""
    if not isinstance(host, dict):
        return ""
    return f" on {host.get('cpu')} ({host.get('torch_cpu_capability')} kernels, torch {host.get('torch')})"


# train's architecture flags, their TrainConfig defaults (not imported: training brings torch; a
# test pins them to TrainConfig's) and help.
ARCHITECTURE_FLAGS = (
    ("--filters", 8, "critical fault classifier filters"),
    ("--hidden", 32, "critical fault classifier hidden units"),
    ("--classifier-members", 1, "CNNs averaged in it (an ensemble)"),
    ("--lead-filters", 16, "lead-time classifier filters"),
    ("--lead-hidden", 64, "its hidden layer width"),
    ("--lead-members", 3, "CNNs averaged in it (an ensemble)"),
    ("--regressor-filters", 48, "lead-time regressor filters"),
    ("--regressor-hidden", 192, "its hidden layer width"),
    ("--regressor-members", 3, "CNNs averaged in it (an ensemble)"),
)


CLASSIFIER_FLAGS = ("--filters", "--hidden", "--classifier-members")  # what --classifier-from keeps
VAL_FRACTION = 0.2  # TrainConfig's (pinned by the same test)


def _architecture(args: argparse.Namespace) -> dict[str, Any]:
    """The architecture flags given, as TrainConfig fields; refused with --fine-tune, which
    trains the starting model's architecture (the model file would describe one it lacks), and
    the classifier's with --classifier-from, which keeps that model's classifier."""
    fields = {flag: flag[2:].replace("-", "_") for flag, _, _ in ARCHITECTURE_FLAGS}  # argparse's dest
    given = {flag: getattr(args, field) for flag, field in fields.items() if getattr(args, field) is not None}
    if args.fine_tune and args.classifier_from:
        raise SafetyMonitorError("--classifier-from: give it or --fine-tune, not both", "classifier-from")
    if given and args.fine_tune:
        flag = next(iter(given))
        raise SafetyMonitorError(f"{flag}: a fine-tune keeps the architecture of {args.fine_tune}", flag[2:])
    kept = [flag for flag in CLASSIFIER_FLAGS if flag in given]
    if args.classifier_from and (kept or args.threshold_on_training):
        flag = kept[0] if kept else "--threshold-on-training"
        raise SafetyMonitorError(f"{flag}: --classifier-from keeps the classifier of {args.classifier_from}", flag[2:])
    return {fields[flag]: value for flag, value in given.items()}


def _train(args: argparse.Namespace) -> int:
    from safety_monitor.data.dataset import load_dataset
    from safety_monitor.learning.evaluate import evaluate, tables
    from safety_monitor.learning.report import figure, write_report
    from safety_monitor.learning.train import TrainConfig, train
    from safety_monitor.runtime.predictor_files import check_model_directory, load_predictor, save_predictor

    check_model_directory(args.out, "out")  # before the training, not after it
    for flag, start_dir in (("--fine-tune", args.fine_tune), ("--classifier-from", args.classifier_from)):
        if start_dir is not None and Path(args.out).resolve() == Path(start_dir).resolve():
            # Saved over the model it started from: gone, with nothing to compare the new one to.
            raise SafetyMonitorError(f"--out is the {flag} model's own directory: write the new model beside it", "out")
    architecture = _architecture(args)
    names = _set_names([args.data, *args.test])  # the training set's row is named beside the tests'
    data_name = names[0][0]
    data = load_dataset(args.data)
    tests = [(name, load_dataset(t)) for name, t in names[1:]]
    robot = str(data.info["robot"])
    init = load_predictor(args.fine_tune, robot) if args.fine_tune else None
    kept = load_predictor(args.classifier_from, robot) if args.classifier_from else None
    lead_time_frame = args.lead_time_frame or (init.lead_time_frame if init else None)
    start = init or kept  # the model whose features and classifier frame are the defaults
    config = TrainConfig(
        seed=args.seed,
        classifier_epochs=args.epochs,
        lead_time_epochs=args.lead_time_epochs,
        regressor_epochs=args.regressor_epochs,
        **architecture,
        lead_schedule=args.lead_schedule,
        regressor_schedule=args.regressor_schedule,
        subtract_initial=args.subtract_initial or bool(start and start.subtract_initial),
        feature_set=args.features or (start.feature_set if start else "omni"),
        classifier_frame=args.classifier_frame or (start.classifier_frame if start else "midsole"),
        test_count=args.test_count,
        val_fraction=args.val_fraction,
        threshold_on_training=args.threshold_on_training,
    )
    if lead_time_frame is not None:  # else the feature set's default, TrainConfig's
        config = dataclasses.replace(config, lead_time_frame=lead_time_frame)
    _refuse_test_sets_before_training(data, tests)
    calibration = [(name, load_dataset(c)) for name, c in _set_names(args.calibrate)]
    _refuse_test_sets(calibration, tests, "calibrate")
    if kept is not None:
        _refuse_kept_classifiers_sets(kept, tests)
    if init is not None:  # its starting weights were trained on its sets (--classifier-from's rule)
        _refuse_kept_classifiers_sets(init, tests, f"the model to fine-tune ({args.fine_tune}, or its lineage)")
    model, _ = train(
        data,
        config,
        log=lambda *a: print(*a, file=sys.stderr),
        calibration=calibration,
        init=init,
        progress=not args.quiet,
        classifier_from=kept,
    )
    report = evaluate(model, [(data_name, data), *tests])
    model.metrics = report
    out = save_predictor(model, args.out)
    markdown = tables(report)
    command = _command_line() or "safety-monitor train ..."
    write_report(
        out,
        report,
        markdown,
        f"# {model.robot} fall predictor\n\nMade by `{command}`; training {model.training['wall_s']:.0f} s"
        f"{_host_words(model.training.get('host'))}.\n{_kept_words(args.classifier_from, kept, model)}"
        f"{_curve_words(model)}",
    )
    figure(model, data, out / "figure.png")
    print(markdown)
    return 0


def _refuse_test_sets_before_training(data: Dataset, tests: list[tuple[str, Dataset]]) -> None:
    """What ``evaluate`` would refuse after the training, refused before it: a test set of another
    robot or sample rate, or a copy of the training set (its report row would be a second
    training-set row)."""
    from safety_monitor.learning.train import fingerprint

    trained_on = fingerprint(data)
    for name, test in tests:
        for key in ("robot", "fps"):
            if test.info[key] != data.info[key]:
                raise SafetyMonitorError(
                    f"test set {name} has {key} {test.info[key]!r}, the training set {data.info[key]!r}", "test"
                )
        if fingerprint(test) == trained_on:
            raise SafetyMonitorError(f"test set {name} is the training set (a copy of it)", "test")


def _kept_words(source: str | None, kept: FallPredictor | None, model: FallPredictor) -> str:
    """Where a kept classifier came from, for the report's header ('' for one trained here)."""
    if kept is None:
        return ""
    return (
        f"\nThe critical fault classifier is {source}'s (trained on data set {kept.dataset_fingerprint[:12]}...), "
        f"its threshold {kept.threshold:.6f} raised to {model.threshold:.6f}; the lead-time components and "
        "baselines trained here.\n"
    )


def _curve_words(model: FallPredictor) -> str:
    """The false-alarm curve at a few rates, for the report's header ('' without one)."""
    curve = model.false_alarm_curve
    if curve is None:
        return ""
    points = ", ".join(f"{rate:g}: {model.threshold_at_fpr(rate):.4f}" for rate in (0.02, 0.05, 0.1, 0.2, 0.3))
    return (
        f"\nThreshold by false-alarm rate on the {curve.safe_trajectories} {curve.source} safe trajectories "
        f"(whole length; the calibrated threshold {model.threshold:.4f}): {points}.\n"
    )


def _calibrate(args: argparse.Namespace) -> int:
    from pathlib import Path

    from safety_monitor.data.dataset import load_dataset
    from safety_monitor.learning.calibrate import recalibrate
    from safety_monitor.learning.evaluate import evaluate, tables
    from safety_monitor.learning.report import write_report
    from safety_monitor.runtime.predictor_files import check_model_directory, load_predictor, save_predictor

    source, out = Path(args.model), Path(args.out)
    check_model_directory(out, "out")
    if out.resolve() == source.resolve():
        raise SafetyMonitorError("--out is the model's own directory: write the calibrated model beside it", "out")
    model = load_predictor(source)
    tests = [(name, load_dataset(t)) for name, t in _set_names(args.test)]
    for name, test in tests:
        if test.info["robot"] != model.robot:
            raise SafetyMonitorError(
                f"test set {name} is of {test.info['robot']!r}, the model of {model.robot!r}", "test"
            )
    _refuse_what_calibrated_it(model, tests, "--test", "test")  # the model's own calibrations, kept ones
    calibration = [(name, load_dataset(c)) for name, c in _set_names(args.data)]
    _refuse_test_sets(calibration, tests, "data")
    calibrated, entries = recalibrate(model, calibration)
    report = evaluate(calibrated, tests) if tests else {}
    calibrated.metrics = report
    saved = save_predictor(calibrated, out)
    command = _command_line()
    made = f"Calibrated by `{command}` from" if command else "Calibrated from"
    # Six places: a threshold raised by 5e-5 printed as unchanged with four.
    sets = ", ".join(f"{e['name']} ({e['safe_trajectories']} safe: {float(e['threshold']):.6f})" for e in entries)  # type: ignore[arg-type]
    summary = f"threshold {model.threshold:.6f} -> {calibrated.threshold:.6f} after {sets}"
    markdown = (
        tables(report)
        if tests
        else "Not evaluated at the new threshold: `safety-monitor evaluate --model DIR --data DIR`.\n"
    )
    write_report(saved, report, markdown, f"# {model.robot} fall predictor\n\n{made} {source}: {summary}.\n")
    print(summary, file=sys.stderr)
    print(markdown)
    return 0


def _curve(args: argparse.Namespace) -> int:
    from pathlib import Path

    from safety_monitor.data.dataset import load_dataset
    from safety_monitor.learning.calibrate import add_false_alarm_curve
    from safety_monitor.runtime.predictor_files import (
        REPORT_FILES,
        check_model_directory,
        load_predictor,
        replace_files,
        save_predictor,
    )

    source, out = Path(args.model), Path(args.out)
    check_model_directory(out, "out")
    model = add_false_alarm_curve(load_predictor(source), load_dataset(args.data))
    same = out.resolve() == source.resolve()
    # Another folder: the model it held goes with its report, and the source's report, the one
    # that describes this model, comes with it (a file the source lacks is not left behind).
    save_predictor(model, out, keep_report=same)
    if not same:  # all of them or none: a report.md beside another model's report.json describes neither
        replace_files(out, {name: (source / name).read_bytes() for name in REPORT_FILES if (source / name).is_file()})
    print(_curve_words(model).strip())
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from safety_monitor.data.dataset import load_dataset
    from safety_monitor.learning.evaluate import evaluate, tables
    from safety_monitor.runtime.monitor import monitor_threshold
    from safety_monitor.runtime.predictor_files import check_model_directory, load_predictor
    from safety_monitor.runtime.verdict import MonitorConfig

    if args.rewrite_report:
        if args.threshold is not None or args.alarm_fpr is not None:
            flag = "--threshold" if args.threshold is not None else "--alarm-fpr"
            raise SafetyMonitorError(
                f"--rewrite-report: the report describes the model at its own threshold; {flag} would put "
                "another's tables in it",
                "rewrite-report",
            )
        check_model_directory(args.model, "model")
        if not os.access(args.model, os.W_OK | os.X_OK):
            raise SafetyMonitorError(f"--rewrite-report: {args.model} is not writable", "model")
    model = load_predictor(args.model)
    if args.threshold is not None or args.alarm_fpr is not None:
        import dataclasses

        # The monitor's rules: a threshold in (0, 1), or a rate off the model's curve, not both.
        asked = monitor_threshold(model, MonitorConfig(threshold=args.threshold, alarm_fpr=args.alarm_fpr))
        how = f"--threshold {args.threshold:g}" if args.threshold is not None else f"--alarm-fpr {args.alarm_fpr:g}"
        # Said with the tables (and in each set's JSON): they were made at another threshold.
        asked_line = f"Evaluated at the alarm threshold {asked:.4f} ({how}; the model's own {model.threshold:.4f})"
        model = dataclasses.replace(model, threshold=asked)  # the classifier's alarm threshold
    else:
        asked_line = None
    datasets = []
    for name, d in _set_names(args.data):
        dataset = load_dataset(d)
        if dataset.info["robot"] != model.robot:
            raise SafetyMonitorError(
                f"dataset {d} is of {dataset.info['robot']!r}, the model of {model.robot!r}", "robot"
            )
        datasets.append((name, dataset))
    if args.rewrite_report:
        _refuse_what_calibrated_it(model, datasets, "--rewrite-report", "data")
    report = evaluate(model, datasets)
    if args.rewrite_report:
        import shlex

        from safety_monitor.learning.report import rewrite_report

        data = [word for d in args.data for word in ("--data", d)]
        command = _command_line() or shlex.join(
            ["safety-monitor", "evaluate", "--model", args.model, *data, "--rewrite-report"]
        )
        header = f"# {model.robot} fall predictor\n{_curve_words(model)}"
        rewrite_report(Path(args.model), report, tables(report), command, header)
    if args.json:
        if asked_line is not None:
            report = {name: {**metrics, "alarm_threshold": model.threshold} for name, metrics in report.items()}
        print(json.dumps(report))
    else:
        print(tables(report) if asked_line is None else f"{asked_line}\n\n{tables(report)}")
    return 0


def _check_output(path: str | None, field: str, suffix: str | None = None) -> None:
    """Refuse, before any simulation, an output file that could not be written at the end."""
    if path is None:
        return
    target = Path(path)
    parent = target.parent if str(target.parent) else Path(".")
    if target.is_dir():
        raise SafetyMonitorError(f"--{field} {path} is a folder; give a file name", field)
    if not parent.is_dir():
        raise SafetyMonitorError(f"--{field} {path}: folder {parent} does not exist", field)
    if suffix is not None and target.suffix.lower() != suffix:
        raise SafetyMonitorError(f"--{field} {path} must end in {suffix}", field)
    existed = target.exists()
    try:  # the one sure test (permissions, read-only mounts, /proc): open it for appending
        with open(target, "ab"):
            pass
        if not existed:
            target.unlink()
    except OSError as exc:
        raise SafetyMonitorError(f"--{field} {path} is not writable: {exc.strerror}", field) from None


_positive_int = int_at_least(1)  # counts such as --workers
_seed = int_at_least(0)


def _step_thresholds() -> str:
    """The false-alarm rates the shipped ``step`` asks each robot's model for, for the help texts."""
    from controller.step_fallback import STEP_CONFIGS

    rates = ", ".join(f"{robot} {config.alarm_fpr}" for robot, config in STEP_CONFIGS.items())
    fixed = ", ".join(f"{robot} {config.alarm_threshold}" for robot, config in STEP_CONFIGS.items())
    return f"the model's threshold at false-alarm rate {rates}; {fixed} for a model without a curve"


def _add_state_argument(
    p: argparse.ArgumentParser,
    default: str | None = "true",
    help: str = "what the controller and monitor see: the simulator's state, or the estimator's (IMU, encoders, F/T)",
) -> None:
    from safety_monitor.data.states import STATES

    p.add_argument("--state", choices=STATES, default=default, help=help)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="safety-monitor", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    robots = f"one of {', '.join(sorted(ROBOTS))}"

    p = sub.add_parser("stand", help="stand a robot under the QP, push it a little, print balance figures")
    p.add_argument("--robot", default="talos", help=robots)
    p.add_argument("--duration", type=float, default=4.0, help="simulated time [s] (default: 4)")
    p.add_argument(
        "--push", type=float, default=None, help="0.075 s forward torso push [N] (default: 0.3x the abrupt threshold)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_stand)

    p = sub.add_parser("simulate", help="run one push with the fall monitor and a fallback in the loop")
    p.add_argument("--robot", default="talos", help=robots)
    p.add_argument("--fault", choices=("abrupt", "incipient", "intermittent"), required=True)
    p.add_argument(
        "--force", type=float, required=True, help="impulse amplitude or trapezoid plateau [N] (intermittent: the 2nd)"
    )
    p.add_argument(
        "--first-force", type=float, default=None, help="intermittent: 1st push [N] (default: half threshold)"
    )
    p.add_argument("--direction", type=float, default=0.0, help="push azimuth [deg], 0 = forward")
    p.add_argument("--body", default=None, help="pushed body (default: the torso)")
    p.add_argument("--seed", type=_seed, default=0, help="seeds the push onset (uniform in 1-2 s)")
    p.add_argument(
        "--model",
        default=None,
        help="fall predictor directory, or none (default: the robot's shipped one)",
    )
    p.add_argument("--fallback", default="none", choices=("none", *FALLBACKS))
    p.add_argument(
        "--reflex",
        choices=("auto", "on", "off"),
        default="auto",
        help="the capture-point reflex (the capture point out of the support polygon, every control tick) as a "
        "second trigger of the fallback: auto, beside the monitor where the fallback asks for it (step); on (with "
        "--model none: the only trigger); off (the monitor alone)",
    )
    p.add_argument(
        "--threshold",
        type=float,
        help="the monitor's alarm probability threshold (default: the model's, or step's eager one: "
        f"{_step_thresholds()})",
    )
    p.add_argument(
        "--alarm-fpr",
        type=float,
        help="instead of --threshold, the false-alarm rate to alarm at: the model's threshold there, from its curve",
    )
    p.add_argument(
        "--capture-point-rule",
        action="store_true",
        help="also alarm on the capture-point rule stored with the model, whichever comes first",
    )
    p.add_argument(
        "--monitor", choices=("thread", "process"), default="thread", help="run the monitor in the loop or a worker"
    )
    _add_state_argument(p)
    p.add_argument("--duration", type=float, default=None, help="simulated time [s] (default: 3 s after the push)")
    p.add_argument(
        "--solver", default="osqp", help="osqp (kept workspace), daqp (dense active set) or any qpsolvers backend name"
    )
    p.add_argument("--plot", default=None, help="write a PNG of CoM height, fault window and alarm")
    p.add_argument("--video", default=None, help="write an MP4 (MuJoCo offscreen renderer, software GL)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_simulate)

    p = sub.add_parser("demo", help="the shipped model on safe and unsafe pushes of each fault type, with a plot")
    p.add_argument("--robot", default="talos", help=robots)
    p.add_argument("--model", default=None, help="fall predictor directory (default: the shipped one)")
    p.add_argument(
        "--fallback",
        action="append",
        choices=FALLBACKS,
        help="a column per fallback (repeatable; default: recover, step)",
    )
    _add_state_argument(p)
    p.add_argument("--seed", type=_seed, default=0, help="seeds the pushes' onsets (default: 0)")
    p.add_argument("--workers", type=_positive_int, default=2, help="parallel simulations (default: 2)")
    p.add_argument("--plot", default="demo.png", help="PNG to write (default: demo.png)")
    p.set_defaults(func=_demo)

    p = sub.add_parser("fallbacks", help="measure recovery rate, impact severity and false triggers of fallbacks")
    p.add_argument("--quiet", action="store_true", help="no progress bar (none is drawn unless stderr is a terminal)")
    p.add_argument("--robot", default="talos", help=robots)
    p.add_argument("--model", default=None, help="fall predictor directory (default: the shipped one)")
    p.add_argument(
        "--fallback", action="append", default=None, choices=FALLBACKS, help="repeatable; default: all of them"
    )
    p.add_argument(
        "--fault", action="append", default=None, choices=FAULT_TYPES, help="repeatable; default: abrupt, incipient"
    )
    p.add_argument("--count", type=_positive_int, default=10, help="would-fall and safe pushes per fault type")
    p.add_argument(
        "--trigger",
        choices=TRIGGERS,
        default="policy",
        help="engage each fallback on its own trigger (the monitor's alarm, and for step the capture-point "
        "reflex's too); on the monitor's alarm alone; on it or the capture-point reflex's (the capture point out "
        "of the support polygon, every control tick), whichever comes first; or at the push onset (a perfect "
        "predictor's bound)",
    )
    p.add_argument(
        "--threshold",
        type=float,
        default=None,
        help=f"alarm probability threshold (default: the model's, or the one a fallback asks for: step's, "
        f"{_step_thresholds()})",
    )
    p.add_argument(
        "--directions", choices=("sagittal", "omni"), default="sagittal", help="forward pushes (default), any azimuth"
    )
    _add_state_argument(p)
    p.add_argument(
        "--max-severity", type=float, default=1.6, help="would-fall pushes: 1.05 to this x threshold (default 1.6)"
    )
    p.add_argument("--seed", type=_seed, default=0, help="seeds the draw of pushes (default: 0)")
    p.add_argument("--workers", type=_positive_int, default=2, help="parallel simulations (default: 2)")
    p.add_argument("--json", action="store_true")
    p.add_argument(
        "--runs",
        default=None,
        metavar="FILE",
        help="also write one JSON object per run (push, fallback, trigger, outcome) to FILE, JSON Lines",
    )
    p.set_defaults(func=_fallbacks)

    p = sub.add_parser("generate", help="generate a fault dataset (Parquet shards + meta/)")
    p.add_argument("--quiet", action="store_true", help="no progress bar (none is drawn unless stderr is a terminal)")
    p.add_argument("--robot", default="talos", help=robots)
    p.add_argument("--count", required=True, help="e.g. abrupt=900,incipient=900,intermittent=100")
    p.add_argument("--out", required=True, help="dataset folder (a rerun resumes it)")
    p.add_argument("--seed", type=_seed, default=0)
    p.add_argument("--workers", type=_positive_int, default=None, help="parallel simulations (default: all cores)")
    p.add_argument("--executor", choices=("local", "ray"), default="local")
    p.add_argument("--address", default=None, help="Ray cluster address to join (with --executor ray)")
    p.add_argument("--domain", choices=("nominal", "hardware-like"), default="nominal")
    _add_state_argument(
        p, None, "what the controller and monitor run on (default: the estimate in the hardware-like domain, else true)"
    )
    p.add_argument(
        "--directions",
        choices=("omni", "sagittal"),
        default="omni",
        help="omni: every azimuth and pushed link; sagittal: forward on the torso (the paper's Table I)",
    )
    p.add_argument("--shard-size", type=int, default=20, help="episodes per Parquet shard")
    p.add_argument(
        "--no-sole-release",
        action="store_true",
        help="the standing QP without its sole release (how the data sets made before 2026-12-24 were made)",
    )
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(
        interrupt_hint="; the finished shards are kept: run the same command again to resume", func=_generate
    )

    p = sub.add_parser("train", help="train the fall predictor (three 1D CNNs) and its baselines")
    p.add_argument("--quiet", action="store_true", help="no progress bar (none is drawn unless stderr is a terminal)")
    p.add_argument("--data", required=True, help="training dataset (abrupt + incipient; intermittent kept for test)")
    p.add_argument("--test", action="append", default=[], help="extra test-only dataset (repeatable)")
    p.add_argument(
        "--calibrate",
        action="append",
        default=[],
        help="deployment-domain dataset whose safe trajectories must raise no alarm: raises the threshold (repeatable)",
    )
    p.add_argument("--out", required=True, help="model directory to write")
    p.add_argument("--seed", type=_seed, default=0)
    p.add_argument(
        "--epochs",
        type=int,
        default=8,
        help="critical fault classifier epochs, and the logistic baseline's (default: 8; with --classifier-from: "
        "the baseline's only)",
    )
    p.add_argument("--lead-time-epochs", type=int, default=60, help="lead-time classifier epochs (default: 60)")
    p.add_argument("--regressor-epochs", type=int, default=400, help="lead-time regressor epochs (default: 400)")
    # Architecture: None is TrainConfig's default (a fine-tune keeps the model's and refuses these).
    for flag, usual, words in ARCHITECTURE_FLAGS:
        beside = " or --classifier-from" if flag in CLASSIFIER_FLAGS else ""
        p.add_argument(flag, type=int, default=None, help=f"{words}; default {usual}, not with --fine-tune{beside}")
    p.add_argument(
        "--lead-schedule",
        choices=("constant", "cosine"),  # learning.train.SCHEDULES (not imported: it brings torch)
        default="constant",
        help="the lead-time classifier's learning rate kept or annealed to 0 over its epochs (default: constant)",
    )
    p.add_argument(
        "--regressor-schedule",
        choices=("constant", "cosine"),  # learning.train.SCHEDULES (not imported: it brings torch)
        default="cosine",
        help="the regressor's learning rate kept or annealed to 0 over its epochs (default: cosine)",
    )
    p.add_argument("--subtract-initial", action="store_true", help="subtract each episode's first sample")
    p.add_argument(
        "--features",
        choices=tuple(FEATURE_SETS),
        default=None,
        help="omni (default; with --fine-tune or --classifier-from: the model's): frontal plane too; omni-cp: and "
        "the capture point's margin to the support polygon; sagittal: the paper's features",
    )
    for component, default in (("classifier", "midsole"), ("lead-time", "dcm")):
        p.add_argument(
            f"--{component}-frame",
            choices=FRAMES,
            default=None,
            help=f"the {component} networks' windows as recorded (midsole) or turned into the DCM's frame (dcm); "
            f"default {default} (sagittal features: midsole; with --fine-tune"
            + (" or --classifier-from" if component == "classifier" else "")
            + ": the model's)",
        )
    p.add_argument(
        "--test-count",
        type=int,
        default=200,
        help="abrupt + incipient episodes held out for test, exactly (each fault type and outcome its share, rounded)",
    )
    p.add_argument(
        "--val-fraction",
        type=float,
        default=VAL_FRACTION,
        help=f"the share of the rest that validates (checkpoints and the threshold; default {VAL_FRACTION})",
    )
    p.add_argument(
        "--threshold-on-training",
        action="store_true",
        help="each epoch's threshold keeps the training set's safe trajectories quiet too (for large sets)",
    )
    p.add_argument(
        "--fine-tune",
        metavar="MODEL",
        help="start from this model's weights, scalers, feature set, frames and architecture; a set it (or a "
        "model it came from) was trained or calibrated on is refused as --test, as with --classifier-from",
    )
    p.add_argument(
        "--classifier-from",
        metavar="MODEL",
        help="keep this model's critical fault classifier, scaler and threshold (only ever raised: by the safe "
        "trajectories of the training and validation splits, then --calibrate) and train the lead-time components "
        "and baselines; its feature set, classifier frame and --subtract-initial are the defaults",
    )
    p.set_defaults(func=_train)

    p = sub.add_parser(
        "calibrate", help="raise a trained model's threshold until no safe trajectory of the given sets alarms"
    )
    p.add_argument("--model", required=True, help="model directory to start from (left as it is)")
    p.add_argument(
        "--data", action="append", required=True, help="calibration dataset whose safe trajectories must stay quiet"
    )
    p.add_argument("--test", action="append", default=[], help="dataset to evaluate the calibrated model on")
    p.add_argument("--out", required=True, help="model directory to write")
    p.set_defaults(func=_calibrate)

    p = sub.add_parser(
        "curve",
        help="give a model trained before false-alarm curves (model.json format 3 or 4) the one train stores now, "
        "from its own training set (its validation split rebuilt and checked against the training record)",
    )
    p.add_argument("--model", required=True, help="the model directory")
    p.add_argument("--data", required=True, help="the data set the model was trained on")
    p.add_argument("--out", required=True, help="where to write the model (its own directory: in place)")
    p.set_defaults(func=_curve)

    p = sub.add_parser("evaluate", help="evaluate a model and the baselines on datasets")
    p.add_argument(
        "--threshold", type=float, help="evaluate the classifier at this alarm threshold (default: the model's)"
    )
    p.add_argument(
        "--alarm-fpr", type=float, help="instead of --threshold, at the model's threshold for this false-alarm rate"
    )
    p.add_argument("--model", required=True)
    p.add_argument("--data", action="append", required=True, help="dataset (repeatable)")
    p.add_argument("--json", action="store_true")
    p.add_argument(
        "--rewrite-report",
        action="store_true",
        help="write these tables into the model's directory as its report (report.md, report.json, the metrics "
        "in model.json; its header and figure kept, the weights unchanged); not with --threshold or --alarm-fpr",
    )
    p.set_defaults(func=_evaluate)

    p = sub.add_parser("thresholds", help="find the push-recovery thresholds by bisection")
    p.add_argument("--quiet", action="store_true", help="no progress bar (none is drawn unless stderr is a terminal)")
    p.add_argument("--robot", default="talos", help=robots)
    p.add_argument("--tolerance", type=float, default=0.02, help="relative width of the final bracket")
    p.add_argument("--azimuths", type=int, default=8, help="push azimuths, evenly spaced from 0 deg (8: every 45)")
    p.add_argument("--link", action="append", help="pushed link (repeatable; default: the robot's pushed links)")
    p.add_argument(
        "--fault", action="append", choices=("abrupt", "incipient"), help="repeatable; default: abrupt, incipient"
    )
    _add_state_argument(p, "true", "the controller on the simulator's state or the estimator's (sensor noise: seed 0)")
    p.add_argument("--workers", type=_positive_int, default=1, help="worker processes")
    p.add_argument("--json", action="store_true", help="print one JSON array")
    p.add_argument("--python", action="store_true", help="print the entry for safety_monitor/data/calibration.py")
    p.add_argument(
        "--plot-recorded", metavar="PNG", help="plot the thresholds recorded in the calibration module; no simulation"
    )
    p.set_defaults(func=_thresholds)

    p = sub.add_parser("export", help="write the three networks as ONNX files, scalers and thresholds as JSON")
    p.add_argument("--robot", help=f"{robots}: whose shipped model (default talos); with --model, its robot checked")
    p.add_argument("--model", help="predictor directory (default: the robot's shipped one)")
    p.add_argument("--onnx", required=True, metavar="DIR", help="output directory")
    p.set_defaults(func=_export)
    return parser


# The library's fields that a command-line option of another name sets (an error naming
# classifier_epochs told a user of --epochs nothing).
OPTION_OF_FIELD = {
    "classifier_epochs": "--epochs",
    "force_n": "--force",
    "first_force_n": "--first-force",
    "duration_s": "--duration",
    "direction_deg": "--direction",
    "shard_size": "--shard-size",
    "alarm_fpr": "--alarm-fpr",
    "val_fraction": "--val-fraction",
}


def error_message(exc: SafetyMonitorError) -> str:
    """The error's text, with the field it names appended where the text does not say it (an
    option's or a file's field: ``--alarm-fpr`` and ``alarm_fpr`` are the same), and the option
    that sets a field of another name."""
    message, field = str(exc), getattr(exc, "field", None)
    option = OPTION_OF_FIELD.get(field or "")
    if option is not None:
        if option not in message:
            message += f" (option {option})"
    elif field and field.replace("_", "-") not in message.replace("_", "-"):
        message += f" (field: {field})"
    return message


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except BrokenPipeError:
        # The reader went away (`safety-monitor evaluate ... | head`): no traceback, and no second
        # error when Python flushes stdout at exit.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except SafetyMonitorError as exc:
        print(f"safety-monitor: error: {error_message(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"safety-monitor: interrupted{getattr(args, 'interrupt_hint', '')}", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
