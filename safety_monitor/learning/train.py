"""Train the three components (critical fault classifier, lead-time classifier, lead-time
regressor) and the learned baseline, tune every threshold on validation, save the model.

Split as in the paper: ``test_count`` abrupt + incipient episodes reserved for test, the rest
80 / 20 train / validation, stratified by fault type and outcome; intermittent and hardware-like
sets are test-only. Simulated training windows start at the fault onset.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import platform
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from models.dcm_frame import DcmFrame, check_frame, frame_of
from models.features import FEATURE_SETS, feature_set
from robots.errors import InvalidConfigError
from robots.numbers import finite_float, is_number
from safety_monitor.data.dataset import Dataset, named_sets
from safety_monitor.learning.baselines import RULES, tune_rule
from safety_monitor.learning.cnn import Cnn1d, CnnConfig
from safety_monitor.learning.metrics import (
    first_alarms,
    lowest_threshold_with_zero_fpr,
    outcomes,
    summarise,
    thresholds_by_false_alarm_rate,
)
from safety_monitor.learning.windows import WINDOW, Episode, Windows, episodes_from, make_windows, split_episodes
from safety_monitor.progress import progress_bar
from safety_monitor.runtime.numpy_cnn import NumpyCnn, fault_probability, merge_members, sigmoid
from safety_monitor.runtime.predictor import FALSE_ALARM_LEVELS, FallPredictor, FalseAlarmCurve, lead_time_class
from safety_monitor.runtime.scaler import MinMaxScaler

SCHEDULES = ("constant", "cosine")  # the lead-time networks' learning rate over their epochs


@dataclass(frozen=True)
class TrainConfig:
    seed: int = 0
    test_count: int = 200
    val_fraction: float = 0.2
    classifier_epochs: int = 8
    lead_time_epochs: int = 60
    regressor_epochs: int = 400
    batch_size: int = 256
    learning_rate: float = 1e-3
    filters: int = 8
    hidden: int = 32
    # Critical fault classifier members: this many CNNs of filters / hidden, each from its own
    # initial weights and batch order, merged each epoch into one that averages their logits (see
    # merge_members); each epoch's checkpoint judges the merged one. 1: one network, as the paper.
    classifier_members: int = 1
    # Lead-time classifier members: twice the paper's width; with unweighted classes and
    # the interval offsets tuned on validation this met >= 0.95 on [0,1] and (1,2] (8 filters /
    # 32 units with sqrt weights: 0.88-0.93 on (1,2]).
    lead_filters: int = 16
    lead_hidden: int = 64
    lead_class_weights: str = "none"  # none, sqrt or inverse class frequency
    # Lead-time classifier: an ensemble of this many CNNs from their own initial weights and batch
    # orders, outputs averaged (saved as one CNN, see merge_members).
    lead_members: int = 3
    # Its learning rate over its epochs, as the regressor's: "constant" (the default, every model
    # shipped until 2026-12-24) or "cosine". Measured on G1 (docs/experiments.md, 2026-12-24,
    # twenty-first session): three 16 / 64 members at 30 constant epochs fitted their own training
    # windows no better than the test sets' (0.93 / 0.93); three 48 / 192 at 60 cosine epochs 0.95 /
    # 0.94 there and 0.94-0.95 / 0.94-0.96 on the test sets.
    lead_schedule: str = "constant"
    regressor_range_s: float = 1.0  # lead times the regressor is trained on: [0, this]
    # The regressor: its own architecture, members and learning-rate schedule ("constant" or
    # "cosine": annealed to 0 over its epochs). Measured on Talos's sets made with the sole release
    # (docs/experiments.md, 2026-12-24): three 16-filter / 64-unit members at 120 constant-rate
    # epochs had a max error of 0.10-0.17 s, as large on their own training windows (underfit);
    # three 48 / 192 members at 400 cosine epochs a mean of 0.008-0.010 s against 0.014-0.015 s,
    # 15 of 32 (set, sector) cells over 0.05 s against 29. It runs once per alarm (merged:
    # 144 / 576, about 85 us against 23 us), never on the ticks before it.
    regressor_filters: int = 48
    regressor_hidden: int = 192
    regressor_members: int = 3
    regressor_schedule: str = "cosine"
    tune_interval_offsets: bool = True  # per-interval logit offsets chosen on validation windows
    regressor_loss: str = "mse"  # mse (the paper's), huber (0.1 s) or l1
    # Std of Gaussian noise on the lead-time classifier's scaled inputs in training (0: none).
    # Measured (3 members, seed 0), (1,2] accuracy on hardware-like data: 0.88 without, 0.97 with
    # 0.01 on the first data set; on the regenerated one (same seeds, QP pattern fix) 0.01 gave
    # 0.93 (test) / 0.94 (calibration set), 0.02 gave 0.99 / 0.97, chosen on the calibration set;
    # (2,H] is then never predicted. The regressor trains without (one member with noise: no
    # better). All components draw batch orders from one generator, so this option also
    # reshuffles the regressor's.
    lead_classifier_noise: float = 0.02
    subtract_initial: bool = False
    checkpoint_max_fpr: float = 0.0  # the paper's third saving criterion (trajectory-level FPR)
    # Each epoch's threshold keeps the training set's safe trajectories quiet too, not only the
    # validation set's (train FPR 0 then holds by construction and the epochs compete on lead).
    # On large sets the validation threshold lets a few training safe trajectories alarm at every
    # epoch but the first, and the checkpoint rule then keeps that first one (docs/experiments.md).
    threshold_on_training: bool = False
    threads: int = 2
    # "omni" (CoM, torso and leg roll as well as pitch) or the paper's "sagittal" features.
    feature_set: str = "omni"
    # Each component's windows as recorded ("midsole") or turned into the DCM's frame ("dcm",
    # models.dcm_frame). Measured on Talos's and G1's omnidirectional sets (docs/experiments.md):
    # the lead-time components gain in accuracy and error; the classifier's lead is robot-dependent.
    classifier_frame: str = "midsole"
    # None: "dcm" for the omni feature sets, "midsole" for the sagittal ones (dcm needs the frontal plane),
    # resolved when built: dataclasses.replace(config, feature_set=...) keeps it; pass lead_time_frame=None too.
    lead_time_frame: str = None  # type: ignore[assignment]

    def __post_init__(self) -> None:
        feature_set(self.feature_set)  # names the field when unknown
        if self.lead_time_frame is None:
            default = "midsole" if self.feature_set.startswith("sagittal") else "dcm"
            object.__setattr__(self, "lead_time_frame", default)
        self._check_numbers()
        check_frame(self.classifier_frame, "classifier_frame")
        check_frame(self.lead_time_frame, "lead_time_frame")
        names = feature_set(self.feature_set)
        for field, frame, columns in (
            ("classifier_frame", self.classifier_frame, names.classifier),
            ("lead_time_frame", self.lead_time_frame, names.lead_time),
        ):
            try:  # the frame itself knows which features it needs
                frame_of(frame, columns)
            except InvalidConfigError as exc:
                raise InvalidConfigError(
                    f"{field} dcm needs the frontal plane: not the {self.feature_set} features ({exc})", field
                ) from exc
        for field in ("classifier_frame", "lead_time_frame"):
            if self.subtract_initial and getattr(self, field) == "dcm":
                # The DCM frame's omega comes from com_z_m, about 0 once the first sample is taken
                # off (clamped: omega 99 1/s for 3.3): the azimuth would be the velocity's alone.
                raise InvalidConfigError(f"subtract_initial and {field} dcm do not go together", field)
        if self.regressor_loss not in ("mse", "huber", "l1"):
            raise InvalidConfigError("regressor_loss must be mse, huber or l1", "regressor_loss")
        for field in ("lead_schedule", "regressor_schedule"):
            if getattr(self, field) not in SCHEDULES:
                raise InvalidConfigError(f"{field} must be {' or '.join(SCHEDULES)}", field)
        if self.lead_class_weights not in ("none", "sqrt", "inverse"):
            raise InvalidConfigError("lead_class_weights must be none, sqrt or inverse", "lead_class_weights")

    def _check_numbers(self) -> None:
        """Every count a whole number, every rate a finite one in its range, every switch a bool:
        each by name, before any epoch (torch and NumPy would fail deep inside, or not at all)."""
        for name, least in (
            ("seed", 0),
            ("test_count", 0),
            ("classifier_epochs", 1),
            ("lead_time_epochs", 1),
            ("regressor_epochs", 1),
            ("batch_size", 1),
            ("filters", 1),
            ("hidden", 1),
            ("lead_filters", 1),
            ("lead_hidden", 1),
            ("lead_members", 1),
            ("classifier_members", 1),
            ("regressor_filters", 1),
            ("regressor_hidden", 1),
            ("regressor_members", 1),
            ("threads", 1),
        ):
            value = getattr(self, name)
            if not is_number(value) or isinstance(value, float | np.floating):
                raise InvalidConfigError(f"{name} must be a whole number, got {value!r}", name)
            if value < least:
                raise InvalidConfigError(f"{name} must be at least {least}, got {value}", name)
        for name, low, high, what in (
            ("val_fraction", 0.0, 1.0, "in (0, 1)"),
            ("learning_rate", 0.0, math.inf, "positive"),
            ("regressor_range_s", 1.0, math.inf, "at least 1 s"),
            ("lead_classifier_noise", 0.0, math.inf, ">= 0"),
            ("checkpoint_max_fpr", 0.0, 1.0, "in [0, 1]"),
        ):
            value = getattr(self, name)
            closed_low = name in ("regressor_range_s", "lead_classifier_noise", "checkpoint_max_fpr")
            ok = finite_float(value) is not None and (low <= value if closed_low else low < value)
            if not (ok and (value <= high if name == "checkpoint_max_fpr" else value < high)):
                raise InvalidConfigError(f"{name} must be a finite number {what}, got {value!r}", name)
        for name in ("tune_interval_offsets", "subtract_initial", "threshold_on_training"):
            if not isinstance(getattr(self, name), bool | np.bool_):
                raise InvalidConfigError(f"{name} must be True or False, got {getattr(self, name)!r}", name)
        for f in dataclasses.fields(self):  # NumPy scalars as Python's: the config goes into model.json
            value = getattr(self, f.name)
            if isinstance(value, np.generic):
                object.__setattr__(self, f.name, value.item())


def fingerprint(dataset: Dataset) -> str:
    """sha256 over the dataset's shard files (content, in order)."""
    digest = hashlib.sha256()
    for shard in dataset.info["shards"]:  # type: ignore[attr-defined]
        digest.update((dataset.root / "data" / shard).read_bytes())
    return digest.hexdigest()


def training_host() -> dict[str, str]:
    """What decides a training run's arithmetic besides its data, seed and thread count: the CPU, the
    kernels torch dispatches to on it, and the library builds. A run is reproducible bit for bit on one
    host (a test); on another the last bits may differ and the epochs amplify them (seen: G1's classifier
    threshold 0.9875 against 0.9850, trained again on the same data, seed and threads on a later day's host)."""
    cpu = platform.processor()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as info:
            cpu = next((line.split(":", 1)[1].strip() for line in info if line.startswith("model name")), cpu)
    except OSError:
        pass
    return {
        "cpu": cpu or "unknown",
        "machine": platform.machine(),
        "torch": torch.__version__,
        "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "numpy": np.__version__,
        "python": platform.python_version(),
    }


def _batches(n: int, size: int, rng: np.random.Generator) -> list[np.ndarray]:
    order = rng.permutation(n)
    return [order[i : i + size] for i in range(0, n, size)]


def _fit(
    net: nn.Module,
    x: np.ndarray,
    y: np.ndarray,
    loss_fn: nn.Module,
    epochs: int,
    config: TrainConfig,
    rng: np.random.Generator,
    on_epoch: object = None,
    noise: float = 0.0,
    bar: tqdm | None = None,
    schedule: str = "constant",
) -> None:
    """Adam on mini-batches; ``noise``: std of Gaussian noise added to each batch's (scaled)
    inputs, drawn from ``rng``; ``bar`` advances by one per epoch; ``schedule``: the learning
    rate kept (constant) or annealed from it to 0 along a half cosine over the epochs (cosine)."""
    optimiser = torch.optim.Adam(net.parameters(), lr=config.learning_rate)
    annealing = torch.optim.lr_scheduler.CosineAnnealingLR(optimiser, epochs) if schedule == "cosine" else None
    xt, yt = torch.from_numpy(x), torch.from_numpy(y)
    for epoch in range(epochs):
        net.train()
        for batch in _batches(len(x), config.batch_size, rng):
            optimiser.zero_grad()
            inputs = xt[batch]
            if noise > 0:
                inputs = inputs + torch.from_numpy(rng.normal(0.0, noise, inputs.shape).astype(np.float32))
            loss = loss_fn(net(inputs), yt[batch])
            loss.backward()
            optimiser.step()
        if annealing is not None:
            annealing.step()
        if callable(on_epoch):
            on_epoch(epoch)
        if bar is not None:
            bar.update()


def _ensemble(
    member: CnnConfig,
    x: np.ndarray,
    y: np.ndarray,
    loss_fn: nn.Module,
    epochs: int,
    config: TrainConfig,
    rng: np.random.Generator,
    *,
    members: int,
    noise: float = 0.0,
    init: tuple[dict[str, np.ndarray], CnnConfig] | None = None,
    bar: tqdm | None = None,
    schedule: str = "constant",
) -> tuple[dict[str, np.ndarray], CnnConfig]:
    """``members`` CNNs of architecture ``member``, each from its own initial weights and batch
    order, merged into one CNN that averages them (see merge_members); returns its parameters
    and architecture. ``init``: fine-tune these (parameters,
    architecture) instead, as one network."""
    if init is not None:
        net = Cnn1d.from_numpy(init[1], init[0])
        _fit(net, x, y, loss_fn, epochs, config, rng, noise=noise, bar=bar, schedule=schedule)
        return net.parameters_numpy(), init[1]
    trained = []
    for _ in range(members):
        net = Cnn1d(member)
        _fit(net, x, y, loss_fn, epochs, config, rng, noise=noise, bar=bar, schedule=schedule)
        trained.append(net.parameters_numpy())
    merged = dataclasses.replace(member, filters=members * member.filters, hidden=members * member.hidden)
    return merge_members(trained), merged  # one member: that CNN as trained


def with_architecture_of(model: FallPredictor, config: TrainConfig) -> TrainConfig:
    """``config`` with ``model``'s architecture: each component one network (an ensemble is
    saved merged into one) of the width it was saved with."""
    return dataclasses.replace(
        config,
        filters=model.classifier_config.filters,
        hidden=model.classifier_config.hidden,
        classifier_members=1,
        lead_filters=model.lead_time_config.filters,
        lead_hidden=model.lead_time_config.hidden,
        lead_members=1,
        regressor_filters=model.regressor_config.filters,
        regressor_hidden=model.regressor_config.hidden,
        regressor_members=1,
    )


def trajectory_rates(
    probabilities: np.ndarray, windows: Windows, episodes: Sequence[Episode], threshold: float
) -> tuple[float, float, float]:
    """Trajectory-level FPR, FNR and mean lead time [s] (over the detected falls) at ``threshold``;
    a rate with no trajectory to count is 0 here (:func:`train` refuses a validation split with no
    safe episode before it judges a threshold on one)."""
    alarms = first_alarms(probabilities, windows.end_time_s, windows.episode, len(episodes), threshold)
    s = summarise(outcomes(episodes, alarms))
    return s.fpr or 0.0, s.fnr or 0.0, s.mean_lead_time_s or 0.0


def tune_interval_offsets(
    logits: np.ndarray, classes: np.ndarray, step: float = 0.05, span: float = 4.0
) -> tuple[float, float, float]:
    """Offsets (0, b1, b2) added to the lead-time logits that maximise the smallest of the
    [0,1] and (1,2] accuracies on these (validation) windows, then the (2,H] accuracy; a grid
    search, ties to the smallest offsets. Cross-entropy training on windows where (1,2] and
    (2,H] are rare leaves the argmax biased toward [0,1]; this moves the decision boundaries
    without retraining."""
    grid = np.arange(-span, span + step / 2, step)
    present = [c for c in range(3) if np.any(classes == c)]
    best_key: tuple[float, float, float] | None = None
    best = (0.0, 0.0, 0.0)
    for b1 in grid:
        shifted1 = logits[:, 1] + b1
        for b2 in grid:
            predicted = np.argmax(np.stack((logits[:, 0], shifted1, logits[:, 2] + b2), axis=1), axis=1)
            acc = [float(np.mean(predicted[classes == c] == c)) if c in present else 1.0 for c in range(3)]
            key = (min(acc[0], acc[1]), acc[2], -abs(b1) - abs(b2))
            if best_key is None or key > best_key:
                best_key, best = key, (0.0, float(b1), float(b2))
    return best


def check_calibration_set(
    calibration: Dataset,
    training: Dataset,
    name: str,
    training_fingerprint: str | None = None,
    features: str = "omni",
) -> list[Episode]:
    """The safe episodes of a calibration set, after checking it suits ``training``: same robot
    and sample rate, not the training data itself, at least one safe trajectory.
    ``training_fingerprint``: the training set's, if already computed (hashing it reads every shard)."""
    return calibration_safe_episodes(
        calibration,
        name,
        str(training.info["robot"]),
        float(training.info["fps"]),  # type: ignore[arg-type]
        training_fingerprint or fingerprint(training),
        features,
        "the training set",
    )


def calibration_safe_episodes(
    calibration: Dataset, name: str, robot: str, fps: float, training_fingerprint: str, features: str, whose: str
) -> list[Episode]:
    """The safe episodes of calibration set ``name``, after checking it is of ``robot`` at
    ``fps`` [Hz] (``whose``: what those belong to, for the message), is not the training set
    (``training_fingerprint``) and holds at least one safe trajectory."""
    for key, expected in (("robot", robot), ("fps", fps)):
        if calibration.info[key] != expected:
            raise InvalidConfigError(
                f"calibration set {name} has {key} {calibration.info[key]!r} where {whose} has {expected!r}",
                "calibration",
            )
    if fingerprint(calibration) == training_fingerprint:
        raise InvalidConfigError(f"calibration set {name} is the training data set", "calibration")
    safe = [e for e in episodes_from(calibration, FEATURE_SETS[features].classifier) if not e.fell]
    if not safe:
        raise InvalidConfigError(f"calibration set {name} has no safe trajectory", "calibration")
    return safe


def calibration_threshold(
    classifier: dict[str, np.ndarray],
    scaler: MinMaxScaler,
    safe: Sequence[Episode],
    frame: DcmFrame | None,
    subtract_initial: bool,
) -> float:
    """The lowest classifier threshold under which none of the ``safe`` episodes alarms, over each
    whole trajectory (a deployment log has no known onset); the classifier's windows in ``frame``
    (None: as recorded), the run's first sample subtracted or not."""
    w = make_windows(safe, from_fault=False, subtract_initial=subtract_initial, frame=frame)
    p = fault_probability(classifier, scaler.transform(w.x))
    return lowest_threshold_with_zero_fpr(p, w.end_time_s, w.episode, safe)


def split_simulated(
    episodes: Sequence[Episode], test_count: int, val_fraction: float, seed: int
) -> tuple[list[Episode], list[Episode], list[Episode]]:
    """The abrupt and incipient ``episodes`` split into training, validation and test, as
    :func:`train` splits them (the intermittent ones are a test set of their own)."""
    simulated = [e for e in episodes if e.fault_type in ("abrupt", "incipient")]
    if len(simulated) <= test_count:
        raise InvalidConfigError(
            f"{len(simulated)} abrupt + incipient episodes cannot spare {test_count} for test", "test_count"
        )
    return split_episodes(simulated, test_count, val_fraction, seed)


def checkpoint_threshold(parts: Sequence[tuple[np.ndarray, Windows, Sequence[Episode]]]) -> float:
    """The threshold an epoch is judged at: the lowest under which none of the safe episodes of
    any part (probabilities, their windows, the episodes) alarms, and at least 0.5."""
    return max([0.5, *(lowest_threshold_with_zero_fpr(p, w.end_time_s, w.episode, e) for p, w, e in parts)])


def false_alarm_curve(
    classifier: dict[str, np.ndarray],
    scaler: MinMaxScaler,
    episodes: Sequence[Episode],
    frame: DcmFrame | None,
    subtract_initial: bool,
    threshold: float,
    source: str = "validation",
    log: Callable[[str], None] | None = None,
) -> FalseAlarmCurve:
    """The classifier's thresholds at the rates of :data:`FALSE_ALARM_LEVELS`, over the safe
    ``episodes``' whole trajectories (a deployed monitor sees no onset), none above ``threshold``."""
    w = make_windows(episodes, from_fault=False, subtract_initial=subtract_initial, frame=frame)
    p = fault_probability(classifier, scaler.transform(w.x))
    values, n = thresholds_by_false_alarm_rate(p, w.episode, episodes, FALSE_ALARM_LEVELS)
    clamped = [rate for rate, v in zip(FALSE_ALARM_LEVELS, values, strict=True) if v > threshold]
    if clamped and log is not None:
        log(
            f"false-alarm curve: at rates {clamped[0]:g}-{clamped[-1]:g} the model's threshold {threshold:.4f} "
            "is lower than the whole-trajectory one: more safe trajectories may alarm there than the rate says"
        )
    return FalseAlarmCurve(
        fpr=FALSE_ALARM_LEVELS,
        threshold=tuple(min(v, threshold) for v in values),
        safe_trajectories=n,
        source=source,
    )


Part = tuple[np.ndarray, Windows, Sequence[Episode]]  # scaled windows, the windows, their episodes


def check_starting_model(
    model: FallPredictor, config: TrainConfig, dataset: Dataset, what: str, lead_time: bool = True
) -> None:
    """Refuse a ``model`` to start from (``what`` it is, for the message) whose feature set,
    robot, frames, window or sample rate differ from ``config``'s and ``dataset``'s; its
    lead-time frame only if ``lead_time`` (its lead-time components are used)."""
    if model.feature_set != config.feature_set:
        raise InvalidConfigError(
            f"{what} uses {model.feature_set!r} features, the config {config.feature_set!r}", "feature_set"
        )
    if model.robot != dataset.info["robot"]:
        raise InvalidConfigError(f"{what} is for {model.robot!r}", "robot")
    for name, mine, theirs in (
        ("subtract_initial", config.subtract_initial, model.subtract_initial),
        ("classifier_frame", config.classifier_frame, model.classifier_frame),
        *((("lead_time_frame", config.lead_time_frame, model.lead_time_frame),) if lead_time else ()),
        ("window", WINDOW, model.window),
        ("sample_rate_hz", float(dataset.info["fps"]), model.sample_rate_hz),  # type: ignore[arg-type]
    ):
        if mine != theirs:
            raise InvalidConfigError(f"{what} has {name} {theirs!r}, this training {mine!r}", name)


def with_classifier_of(model: FallPredictor, config: TrainConfig) -> TrainConfig:
    """``config`` with the width of ``model``'s critical fault classifier, the one network it was
    saved as; how it was trained is in the record of :func:`classifier_record`."""
    if config.threshold_on_training:
        raise InvalidConfigError(
            "a kept classifier keeps its threshold (raised by the training set's safe trajectories anyway)",
            "threshold_on_training",
        )
    return dataclasses.replace(
        config,
        filters=model.classifier_config.filters,
        hidden=model.classifier_config.hidden,
        classifier_members=1,
    )


def classifier_record(model: FallPredictor) -> dict[str, object]:
    """What a model made from another records of it (``training.classifier_from`` for a kept
    classifier, ``training.fine_tuned_from`` for a fine-tune's starting weights): the data set it
    was trained on and its held-out episodes, its threshold and how that was chosen, and the
    same record of the model it came from in turn."""
    keys = (
        "config",
        "kept_epoch",
        "validation_threshold",
        "calibration",
        "test_episode_indices",
        "fine_tuned_from",
        "classifier_from",
    )
    return {
        "dataset_fingerprint": model.dataset_fingerprint,
        "threshold": model.threshold,
        **{f"training_{key}": model.training.get(key) for key in keys},
    }


# How a model's classifier came from a source in its lineage, as refusals name it.
KEPT, FINE_TUNED = "the kept classifier", "the model it was fine-tuned from"


@dataclass(frozen=True)
class ClassifierSource:
    """A data set a model's critical fault classifier learned from or had its threshold raised
    by: its fingerprint, the episodes its split held out, and the sets that calibrated it.
    ``via``: None for the model's own training set, else how the classifier came from the model
    trained on it (:data:`KEPT`, :data:`FINE_TUNED`: the first step from the model, for messages)."""

    dataset_fingerprint: object
    test_episode_indices: object
    calibration_fingerprints: frozenset[object]
    via: str | None = None


def calibration_fingerprints(entries: object) -> frozenset[object]:
    """The data set fingerprints of a training record's ``calibration`` entries."""
    if not isinstance(entries, list):
        return frozenset()
    return frozenset(c.get("fingerprint") for c in entries if isinstance(c, dict))


def classifier_lineage(model: FallPredictor) -> list[ClassifierSource]:
    """Where ``model``'s classifier comes from: its own training set (which raised a kept
    classifier's threshold) and every model it was kept or fine-tuned from, and the ones those
    came from in turn, back to the set the classifier was first trained on (A kept by B kept by
    C: checking B's set alone let C test on episodes A was trained on; a fine-tune starts from
    weights its parent trained on its own set). An older fine-tune's record, the parent's
    fingerprint alone, gives that set with no held-out episodes: all of it seen."""
    training = model.training
    out = [
        ClassifierSource(
            model.dataset_fingerprint,
            training.get("test_episode_indices"),
            calibration_fingerprints(training.get("calibration")),
        )
    ]
    pending = [(training.get("classifier_from"), KEPT), (training.get("fine_tuned_from"), FINE_TUNED)]
    while pending:
        record, via = pending.pop(0)
        if isinstance(record, str):
            out.append(ClassifierSource(record, None, frozenset(), via))
        elif isinstance(record, dict):
            out.append(
                ClassifierSource(
                    record.get("dataset_fingerprint"),
                    record.get("training_test_episode_indices"),
                    calibration_fingerprints(record.get("training_calibration")),
                    via,
                )
            )
            pending += [(record.get("training_classifier_from"), via), (record.get("training_fine_tuned_from"), via)]
    return out


def check_kept_sets(
    model: FallPredictor,
    dataset_fingerprint: str,
    test: Sequence[Episode],
    calibration: Sequence[tuple[str, str]],
    what: str = KEPT,
) -> None:
    """Refuse what would test or calibrate a classifier started from ``model`` (``what`` it is,
    for the message: its kept classifier, or the model to fine-tune) on what it was trained on:
    a held-out split of a training set of its lineage (:func:`classifier_lineage`) other than the
    one that set held out (its seed, test count and validation fraction give that one back), or
    such a set among the ``calibration`` sets (name, fingerprint); nor train on a set that
    calibrated a classifier of the lineage (its held-out split then tests a threshold it raised)."""
    for source in classifier_lineage(model):
        if dataset_fingerprint in source.calibration_fingerprints:
            # Its held-out split's safe trajectories raised the threshold: an FPR of 0 by construction.
            raise InvalidConfigError(
                f"{what} had its threshold raised on this data set (a calibration set of its lineage): train on "
                "another, whose held-out split tests the alarm",
                "data",
            )
        if dataset_fingerprint == source.dataset_fingerprint:
            recorded = source.test_episode_indices
            if not isinstance(recorded, list) or sorted(e.index for e in test) != sorted(recorded):
                raise InvalidConfigError(
                    f"{what} was trained on this data set and this split holds out other episodes "
                    "(ones it was trained on): train with its seed, test count and validation fraction",
                    "seed",
                )
        for name, print_ in calibration:
            if print_ == source.dataset_fingerprint:
                raise InvalidConfigError(f"calibration set {name} is the data set {what} was trained on", "calibration")


def _kept_threshold(
    model: FallPredictor, seen: Sequence[Episode], frame: DcmFrame | None, say: Callable[[str], None]
) -> float:
    """A kept classifier's threshold: ``model``'s, raised until none of the safe trajectories of
    this training's training and validation splits (``seen``) alarms over its whole length. A
    calibration where the classifier was trained on other pushes; on the same pushes made again
    (a set regenerated from its seeds) only as strong as ``threshold_on_training``."""
    safe = [e for e in seen if not e.fell]
    if not safe:
        return model.threshold
    needed = calibration_threshold(model.classifier, model.classifier_scaler, safe, frame, model.subtract_initial)
    if not needed < 1.0:
        raise InvalidConfigError(
            "a safe trajectory of the training set reaches probability 1 under the kept classifier: "
            "no threshold keeps it quiet",
            "classifier_from",
        )
    threshold = max(model.threshold, needed)
    say(
        f"classifier: kept, threshold {model.threshold:.6f}; {len(safe)} safe training and validation "
        f"trajectories need {needed:.6f}: {threshold:.6f}"
    )
    return threshold


def _train_classifier(
    config: TrainConfig,
    n_features: int,
    training: Part,
    validation: Part,
    init: FallPredictor | None,
    rng: np.random.Generator,
    bar: tqdm,
    say: Callable[[str], None],
) -> tuple[dict[str, np.ndarray], CnnConfig, float, int, list[dict[str, float]]]:
    """The critical fault classifier trained on ``training`` (scaled windows, windows, episodes),
    each epoch judged on ``validation`` (see the checkpoint rule below): its parameters,
    architecture, threshold, the epoch kept and each epoch's record."""
    x_train, train_w, train_e = training
    x_val, val_w, val_e = validation
    k = config.classifier_members
    if init is None:
        member_config = CnnConfig(n_features, WINDOW, config.filters, 3, config.hidden, 1)
        cnn_config = dataclasses.replace(member_config, filters=k * config.filters, hidden=k * config.hidden)
        net = Cnn1d(member_config)
    else:
        member_config = cnn_config = init.classifier_config
        net = Cnn1d.from_numpy(cnn_config, init.classifier)
    best: dict[str, object] = {
        "val_fpr": np.inf,
        "val_fnr": np.inf,
        "val_lead": -np.inf,
        "train_fpr": np.inf,
        "params": None,
        "epoch": -1,
        "threshold": 0.5,
    }
    history: list[dict[str, float]] = []

    def checkpoint(epoch: int, params: dict[str, np.ndarray]) -> None:
        # The paper picks a checkpoint by trajectory-level FPR at a fixed threshold and moves the
        # threshold afterwards; here each epoch gets its own threshold (the lowest with validation
        # FPR 0, at least 0.5) and the paper's criteria compare epochs at those thresholds.
        p_val, p_train = fault_probability(params, x_val), fault_probability(params, x_train)
        fixed_fpr, _, _ = trajectory_rates(p_val, val_w, val_e, 0.5)
        parts = [(p_val, val_w, val_e), *([(p_train, train_w, train_e)] if config.threshold_on_training else [])]
        threshold = checkpoint_threshold(parts)
        val_fpr, val_fnr, val_lead = trajectory_rates(p_val, val_w, val_e, threshold)
        train_fpr, _, _ = trajectory_rates(p_train, train_w, train_e, threshold)
        history.append(
            {
                "epoch": epoch,
                "val_fpr_at_0.5": fixed_fpr,
                "threshold": threshold,
                "val_fpr": val_fpr,
                "val_fnr": val_fnr,
                "val_lead_time_s": val_lead,
                "train_fpr": train_fpr,
            }
        )
        b_val, b_lead, b_train = float(best["val_fpr"]), float(best["val_lead"]), float(best["train_fpr"])  # type: ignore[arg-type]
        # More lead time must not come from missing falls: the miss rate may not grow.
        no_more_misses = val_fnr <= float(best["val_fnr"])  # type: ignore[arg-type]
        save = (
            val_fpr < b_val
            or (val_fpr == b_val and no_more_misses and val_lead > b_lead and train_fpr <= b_train)
            or (
                val_fpr <= config.checkpoint_max_fpr
                and train_fpr <= config.checkpoint_max_fpr
                and no_more_misses
                and val_lead > b_lead
            )
        )
        if save:
            best.update(
                val_fpr=val_fpr,
                val_fnr=val_fnr,
                val_lead=val_lead,
                train_fpr=train_fpr,
                params=params,
                epoch=epoch,
                threshold=threshold,
            )
        say(
            f"classifier epoch {epoch}: val FPR {fixed_fpr:.3f} at 0.5; at {threshold:.4f}: val FPR {val_fpr:.3f}, "
            f"FNR {val_fnr:.3f}, val lead {val_lead:.2f} s, train FPR {train_fpr:.3f}{' (saved)' if save else ''}"
        )

    y_train = train_w.label.astype(np.float32)[:, None]
    by_epoch: list[list[dict[str, np.ndarray]]] = [[] for _ in range(config.classifier_epochs)]

    def judge(epoch: int, member: Cnn1d) -> None:
        by_epoch[epoch].append(member.parameters_numpy())
        if len(by_epoch[epoch]) == k:  # the last member's epoch: the members merged, judged as one
            checkpoint(epoch, merge_members(by_epoch[epoch]))

    for member in [net, *(Cnn1d(member_config) for _ in range(k - 1))]:
        _fit(
            member,
            x_train,
            y_train,
            nn.BCEWithLogitsLoss(),
            config.classifier_epochs,
            config,
            rng,
            bar=bar,
            on_epoch=lambda epoch, m=member: judge(epoch, m),
        )
    classifier = best["params"]
    assert isinstance(classifier, dict)
    threshold = float(best["threshold"])  # type: ignore[arg-type]
    sets = "validation and training" if config.threshold_on_training else "validation"
    if not threshold < 1.0:  # it would never alarm, and saving refuses it after all the training
        raise InvalidConfigError(
            f"every epoch's classifier puts a safe {sets} trajectory at probability 1: no threshold keeps it quiet "
            f"(best epoch {best['epoch']}, threshold {threshold!r}); train longer, or on more safe pushes",
            "data",
        )
    say(f"classifier: epoch {best['epoch']} kept, threshold {threshold:.6f} (lowest with {sets} FPR 0)")
    return classifier, cnn_config, threshold, int(best["epoch"]), history  # type: ignore[call-overload]


def train(
    dataset: Dataset,
    config: TrainConfig | None = None,
    log: object = print,
    calibration: Sequence[tuple[str, Dataset]] = (),
    init: FallPredictor | None = None,
    progress: bool = True,
    classifier_from: FallPredictor | None = None,
) -> tuple[FallPredictor, dict[str, list[Episode]]]:
    """Train on ``dataset`` (abrupt + incipient episodes); returns the model and the episode split
    (``train``, ``val``, ``test``, ``intermittent``).

    ``calibration``: named data sets of the deployment domain (say, safe pushes recorded on the
    robot, which cost no fall). The classifier's threshold, chosen on validation for FPR 0, is
    raised until none of their safe trajectories alarms. They are never trained on.

    ``init``: fine-tune this model instead of training from scratch (the follow-up paper's repair
    of a sagittal model with a little omnidirectional data): its feature set, scalers and
    architectures are kept, its weights are the starting point, each component trains for the
    configured epochs (an ensemble is fine-tuned as the one network it was merged into). As for
    ``classifier_from``, a training set of its lineage is split as that set was (the held-out
    split tests no episode the starting weights were trained on) and is no calibration set; the
    record (``training.fine_tuned_from``) lets later checks follow the lineage.

    ``classifier_from``: keep this model's critical fault classifier, its scaler and threshold
    (an alarm already validated, say on the robot) and train the lead-time components and the
    baselines on ``dataset``: a controller changed since, for instance. Its feature set, frame
    robot, window, sample rate and ``subtract_initial`` must be this training's. The threshold is
    only raised: until none of the training and validation splits' safe trajectories alarms (the
    record's ``validation_threshold``), then by ``calibration``; the held-out split stays a test
    of the alarm as well (on the model's own training set, only the split it held out).

    ``progress``: a bar of epochs (all components together) on stderr, a terminal's only.
    """
    config = TrainConfig() if config is None else config
    if not isinstance(dataset, Dataset):
        raise InvalidConfigError(f"expected a Dataset (load_dataset), got {type(dataset).__name__}", "data")
    if not isinstance(config, TrainConfig):  # {} trained on the defaults
        raise InvalidConfigError(f"config must be a TrainConfig, got {type(config).__name__}", "config")
    for name, value in (("init", init), ("classifier_from", classifier_from)):
        if value is not None and not isinstance(value, FallPredictor):
            raise InvalidConfigError(
                f"{name} must be a FallPredictor (load_predictor), got {type(value).__name__}", name
            )
    pairs = named_sets(calibration, "calibration")  # a one-shot iterable is read once
    if init is not None and classifier_from is not None:
        raise InvalidConfigError(
            "fine-tune a model (init) or keep a model's classifier (classifier_from), not both", "classifier_from"
        )
    if init is not None:
        check_starting_model(init, config, dataset, "the model to fine-tune")
        # The starting model's architecture is what trains, and what training.config records.
        config = with_architecture_of(init, config)
    if classifier_from is not None:
        check_starting_model(classifier_from, config, dataset, "the model whose classifier is kept", lead_time=False)
        config = with_classifier_of(classifier_from, config)
    trained_members = config.classifier_members if classifier_from is None else 0
    epochs = (
        (trained_members + 1) * config.classifier_epochs  # and the logistic baseline's
        + config.lead_members * config.lead_time_epochs
        + config.regressor_members * config.regressor_epochs
    )
    bar = progress_bar(epochs, "train", "epoch", progress)

    def say(message: str) -> None:
        if callable(log):
            with bar.external_write_mode():  # the message above the bar, not through it
                log(message)

    dataset_fingerprint = fingerprint(dataset)
    features = feature_set(config.feature_set)
    calibration_safe = [
        check_calibration_set(cal, dataset, name, dataset_fingerprint, features.name) for name, cal in pairs
    ]
    calibration_prints = [fingerprint(cal) for _, cal in pairs]  # hashing reads every shard: once
    started = time.perf_counter()
    torch.manual_seed(config.seed)
    torch.set_num_threads(config.threads)
    rng = np.random.default_rng(config.seed)
    robot = str(dataset.info["robot"])
    fps = float(dataset.info["fps"])  # type: ignore[arg-type]

    all_classifier = episodes_from(dataset, features.classifier)
    all_lead = episodes_from(dataset, features.lead_time)
    intermittent = [k for k, e in enumerate(all_classifier) if e.fault_type == "intermittent"]
    positions = {e.index: k for k, e in enumerate(all_classifier)}
    train_e, val_e, test_e = split_simulated(all_classifier, config.test_count, config.val_fraction, config.seed)
    say(f"split: {len(train_e)} train, {len(val_e)} validation, {len(test_e)} test, {len(intermittent)} intermittent")
    named_prints = [(name, print_) for (name, _), print_ in zip(pairs, calibration_prints, strict=True)]
    if classifier_from is not None:
        check_kept_sets(classifier_from, dataset_fingerprint, test_e, named_prints)
    if init is not None:  # its weights saw its own training set, and what its lineage saw
        check_kept_sets(init, dataset_fingerprint, test_e, named_prints, "the model to fine-tune (or one it came from)")
    for part, kept, field in (("training", train_e, "test_count"), ("validation", val_e, "val_fraction")):
        if not kept:  # each (fault type, outcome) stratum is split apart: small sets can leave one empty
            raise InvalidConfigError(
                f"the {part} split is empty ({len(train_e)} train, {len(val_e)} validation, {len(test_e)} test): "
                "give more episodes, a smaller test_count or a larger val_fraction",
                field,
            )
    for outcome, fell in (("falling", True), ("safe", False)):
        if not any(e.fell == fell for e in train_e):  # the classifier needs both; the lead-time networks, falls
            raise InvalidConfigError(
                f"the training split holds no {outcome} abrupt or incipient episode (of {len(train_e)}): "
                "train on a data set with falls and safe pushes (safety-monitor generate draws both)",
                "data",
            )
    if not any(not e.fell for e in val_e):  # the threshold is chosen at FPR 0 on these
        raise InvalidConfigError(
            f"the validation split holds no safe episode (of {len(val_e)}): the threshold would be checked on none; "
            "give more episodes or a larger val_fraction",
            "val_fraction",
        )

    # --- critical fault classifier -------------------------------------------------------------
    clf_frame = frame_of(config.classifier_frame, features.classifier)
    lead_frame = frame_of(config.lead_time_frame, features.lead_time)
    train_w = make_windows(train_e, from_fault=True, subtract_initial=config.subtract_initial, frame=clf_frame)
    val_w = make_windows(val_e, from_fault=True, subtract_initial=config.subtract_initial, frame=clf_frame)
    if classifier_from is not None:
        scaler = classifier_from.classifier_scaler
    else:
        scaler = MinMaxScaler.fit(train_w.x) if init is None else init.classifier_scaler
    x_train, x_val = scaler.transform(train_w.x), scaler.transform(val_w.x)
    if classifier_from is None:
        classifier, cnn_config, threshold, kept_epoch, history = _train_classifier(
            config, len(features.classifier), (x_train, train_w, train_e), (x_val, val_w, val_e), init, rng, bar, say
        )
    else:
        classifier, cnn_config = classifier_from.classifier, classifier_from.classifier_config
        threshold, kept_epoch, history = _kept_threshold(classifier_from, (*train_e, *val_e), clf_frame, say), None, []
    validation_threshold = threshold
    calibrated: list[dict[str, object]] = []
    after_calibration: dict[str, float] = {}
    for (name, _), safe, print_ in zip(pairs, calibration_safe, calibration_prints, strict=True):
        needed = calibration_threshold(classifier, scaler, safe, clf_frame, config.subtract_initial)
        if not needed < 1.0:
            raise InvalidConfigError(
                f"calibration set {name}: a safe trajectory reaches probability 1; no threshold keeps it quiet",
                "calibration",
            )
        calibrated.append({"name": name, "fingerprint": print_, "safe_trajectories": len(safe), "threshold": needed})
        threshold = max(threshold, needed)
    if calibrated:
        val_fpr, val_fnr, val_lead = trajectory_rates(fault_probability(classifier, x_val), val_w, val_e, threshold)
        after_calibration = {"val_fpr": val_fpr, "val_fnr": val_fnr, "val_lead_time_s": val_lead}
        say(
            f"classifier: threshold {threshold:.6f} after calibration on {', '.join(n for n, _ in pairs)} "
            f"(validation FNR {val_fnr:.3f}, lead {val_lead:.2f} s)"
        )

    curve = None
    if any(not e.fell for e in val_e):  # a validation split with no safe trajectory has no rate to count
        curve = false_alarm_curve(classifier, scaler, val_e, clf_frame, config.subtract_initial, threshold, log=say)
        at_tenth = curve.threshold[curve.fpr.index(0.1)]
        say(
            f"classifier: false-alarm curve on {curve.safe_trajectories} validation safe trajectories, "
            f"threshold {at_tenth:.4f} at rate 0.1"
        )
    else:
        say("classifier: no safe validation trajectory, no false-alarm curve")

    # --- lead-time classifier and regressor ----------------------------------------------------
    lead_train_e = [all_lead[positions[e.index]] for e in train_e if e.fell]
    lead_w = make_windows(lead_train_e, from_fault=True, subtract_initial=config.subtract_initial, frame=lead_frame)
    lead_scaler = MinMaxScaler.fit(lead_w.x) if init is None else init.lead_time_scaler
    x_lead = lead_scaler.transform(lead_w.x)
    classes = lead_time_class(lead_w.lead_time_s)
    horizon = float(lead_w.lead_time_s.max())
    member_config = CnnConfig(len(features.lead_time), WINDOW, config.lead_filters, 3, config.lead_hidden, 3)
    # Class weights: windows with more than 2 s to go are rare (paper Fig. 3).
    counts = np.maximum(np.bincount(classes, minlength=3).astype(np.float64), 1.0)
    power = {"none": 0.0, "sqrt": 0.5, "inverse": 1.0}[config.lead_class_weights]
    weights = torch.tensor((counts.sum() / (3 * counts)) ** power, dtype=torch.float32)
    lead_params, lead_config = _ensemble(
        member_config,
        x_lead,
        classes,
        nn.CrossEntropyLoss(weight=weights),
        config.lead_time_epochs,
        config,
        rng,
        noise=config.lead_classifier_noise,
        init=None if init is None else (init.lead_time_classifier, init.lead_time_config),
        bar=bar,
        members=config.lead_members,
        schedule=config.lead_schedule,
    )
    # regressor_range_s > 1 lets the regressor learn beyond [0, 1] s (measured: no better at 1.5 s; on
    # 2026-12-24's Talos sets worse, max 0.21-0.42 s against 0.11-0.17 s at 1 s).
    near = lead_w.lead_time_s <= config.regressor_range_s
    regressor_params, regressor_config = _ensemble(
        CnnConfig(len(features.lead_time), WINDOW, config.regressor_filters, 3, config.regressor_hidden, 1),
        x_lead[near],
        lead_w.lead_time_s[near].astype(np.float32)[:, None],
        {"mse": nn.MSELoss(), "huber": nn.HuberLoss(delta=0.1), "l1": nn.L1Loss()}[config.regressor_loss],
        config.regressor_epochs,
        config,
        rng,
        init=None if init is None else (init.regressor, init.regressor_config),
        bar=bar,
        members=config.regressor_members,
        schedule=config.regressor_schedule,
    )
    say(
        f"lead-time components trained on {len(x_lead)} windows ({int(near.sum())} within 1 s); horizon {horizon:.2f} s"
    )
    offsets = (0.0, 0.0, 0.0)
    lead_val_e = [all_lead[positions[e.index]] for e in val_e if e.fell]
    if config.tune_interval_offsets and lead_val_e:
        lead_val_w = make_windows(
            lead_val_e, from_fault=True, subtract_initial=config.subtract_initial, frame=lead_frame
        )
        val_logits = NumpyCnn(lead_params, WINDOW)(lead_scaler.transform(lead_val_w.x))
        offsets = tune_interval_offsets(val_logits, lead_time_class(lead_val_w.lead_time_s))
        say(f"lead-time interval offsets {offsets[1]:+.2f} (1,2], {offsets[2]:+.2f} (2,H] (tuned on validation)")

    # --- baselines -----------------------------------------------------------------------------
    logistic = nn.Linear(WINDOW * len(features.classifier), 1)
    logistic_net = nn.Sequential(nn.Flatten(), logistic)
    y_train = train_w.label.astype(np.float32)[:, None]
    _fit(logistic_net, x_train, y_train, nn.BCEWithLogitsLoss(), config.classifier_epochs, config, rng, bar=bar)
    bar.close()
    logistic_params = {
        "weight": logistic.weight.detach().numpy().astype(np.float32),
        "bias": logistic.bias.detach().numpy().astype(np.float32),
    }
    logistic_val = logistic_probability(logistic_params, x_val)
    logistic_threshold = max(lowest_threshold_with_zero_fpr(logistic_val, val_w.end_time_s, val_w.episode, val_e), 0.5)
    if not logistic_threshold < 1.0:
        raise InvalidConfigError(
            "the logistic baseline puts a safe validation trajectory at probability 1: no threshold keeps it quiet",
            "data",
        )
    baseline_thresholds = {name: tune_rule(name, val_e) for name in RULES}

    model = FallPredictor(
        robot=robot,
        sample_rate_hz=fps,
        window=WINDOW,
        subtract_initial=config.subtract_initial,
        classifier=classifier,
        classifier_config=cnn_config,
        classifier_scaler=scaler,
        threshold=threshold,
        lead_time_classifier=lead_params,
        lead_time_config=lead_config,
        lead_time_scaler=lead_scaler,
        regressor=regressor_params,
        regressor_config=regressor_config,
        horizon_s=horizon,
        logistic=logistic_params,
        logistic_threshold=logistic_threshold,
        baseline_thresholds=baseline_thresholds,
        dataset_fingerprint=dataset_fingerprint,
        interval_offsets=offsets,
        feature_set=features.name,
        classifier_frame=config.classifier_frame,
        lead_time_frame=config.lead_time_frame,
        false_alarm_curve=curve,
        training={
            "config": asdict(config),
            "wall_s": time.perf_counter() - started,
            "train_episodes": len(train_e),
            "val_episodes": len(val_e),
            "test_episodes": len(test_e),
            "classifier_windows": len(x_train),
            "kept_epoch": kept_epoch,
            "validation_threshold": validation_threshold,
            "calibration": calibrated,
            "after_calibration": after_calibration,
            "history": history,
            "test_episode_indices": sorted(e.index for e in test_e),
            "fine_tuned_from": None if init is None else classifier_record(init),
            "classifier_from": None if classifier_from is None else classifier_record(classifier_from),
            "host": training_host(),
        },
    )
    split = {
        "train": train_e,
        "val": val_e,
        "test": test_e,
        "intermittent": [all_classifier[k] for k in intermittent],
    }
    say(f"training wall time {model.training['wall_s']:.1f} s")
    return model, split


def logistic_probability(params: dict[str, np.ndarray], x: np.ndarray) -> np.ndarray:
    logits = x.reshape(len(x), -1).astype(np.float64) @ params["weight"][0].astype(np.float64) + float(
        params["bias"][0]
    )
    return sigmoid(logits)
