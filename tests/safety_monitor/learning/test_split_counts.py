"""The held-out split is exactly ``test_count`` episodes, stratified; the figure of a model that
held none out says whose falls it shows."""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from safety_monitor.learning.windows import Episode, split_episodes

# (fault type, fell) -> episodes: the review's small Talos set (22 abrupt + incipient).
SMALL_STRATA = {("abrupt", False): 7, ("incipient", True): 6, ("abrupt", True): 5, ("incipient", False): 4}


def _episodes(strata: dict[tuple[str, bool], int]) -> list[Episode]:
    out: list[Episode] = []
    for (fault_type, fell), n in strata.items():
        for _ in range(n):
            t = np.arange(3) * 0.025
            out.append(
                Episode(
                    len(out),
                    fault_type,
                    "nominal",
                    t,
                    np.zeros((3, 1)),
                    np.ones(3),
                    0.0,
                    0.0,
                    fell,
                    0.05 if fell else None,
                    {},
                )
            )
    return out


@pytest.mark.parametrize("test_count", range(22))
def test_the_test_split_holds_exactly_test_count_episodes_in_proportion(test_count: int) -> None:
    """Each stratum's share rounded alone: test_count 1 held out none, 3 held out 4."""
    episodes = _episodes(SMALL_STRATA)
    _, _, test = split_episodes(episodes, test_count, 0.2, seed=0)
    assert len(test) == test_count
    held = Counter((e.fault_type, e.fell) for e in test)
    for key, n in SMALL_STRATA.items():
        share = test_count * n / len(episodes)
        assert math.floor(share) <= held[key] <= math.ceil(share), key


@pytest.mark.parametrize(
    "strata",
    [
        SMALL_STRATA,
        # Shapes of sets of thousands, as the shipped models were trained on (test_count 200).
        {("abrupt", False): 700, ("abrupt", True): 300, ("incipient", False): 560, ("incipient", True): 440},
        {("abrupt", False): 1510, ("abrupt", True): 990, ("incipient", False): 1303, ("incipient", True): 1197},
    ],
)
def test_a_split_whose_rounded_shares_add_up_is_the_one_it_always_was(strata: dict[tuple[str, bool], int]) -> None:
    """The shipped models' splits (recorded in their training) are not moved by the exact count."""
    episodes = _episodes(strata)
    total = len(episodes)
    for test_count in (1, 3, 6, 50, 200):
        if test_count >= total:
            continue
        rounded = {key: round(test_count * n / total) for key, n in strata.items()}
        if sum(rounded.values()) != test_count:
            continue
        _, _, test = split_episodes(episodes, test_count, 0.2, seed=0)
        assert Counter((e.fault_type, e.fell) for e in test) == {k: v for k, v in rounded.items() if v}


def test_a_figure_of_a_model_that_held_none_out_does_not_call_training_falls_test_ones(
    trained: Path, small_dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import dataclasses

    from matplotlib.axes import Axes

    from safety_monitor.data.dataset import load_dataset
    from safety_monitor.learning.report import figure
    from safety_monitor.runtime.predictor_files import load_predictor

    titles: list[str] = []
    set_title = Axes.set_title

    def recorded(ax: Axes, text: str, *args: object, **kwargs: object) -> object:
        titles.append(text)
        return set_title(ax, text, *args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(Axes, "set_title", recorded)
    model = load_predictor(trained)
    dataset = load_dataset(small_dataset)
    none_out = dataclasses.replace(model, training={**model.training, "test_episode_indices": []})
    figure(none_out, dataset, tmp_path / "none.png")
    figure(model, dataset, tmp_path / "held.png")
    assert (tmp_path / "none.png").stat().st_size > 0 and (tmp_path / "held.png").stat().st_size > 0
    assert "test" not in titles[0] and "training trajectories" in titles[0]
    assert "unsafe test trajectories" in titles[1]


def test_the_largest_remainders_get_the_extra_episodes_and_the_validation_share_rounds() -> None:
    """Shares 1.5 / 0.9 / 0.6 of 3 round to 4: by largest remainder the strata of 0.9 and 0.6
    each give one more than their floor (the reversed order gave 2, 0, 1); 15 % of 10 remaining
    episodes is 2 validation ones (truncated, 1); a test split of every episode is refused (no
    training set left)."""
    from robots.errors import InvalidConfigError
    from safety_monitor.learning.windows import held_out_counts

    assert held_out_counts([5, 3, 2], 3) == [1, 1, 1]
    episodes = _episodes({("abrupt", False): 10})
    train, val, test = split_episodes(episodes, 0, 0.15, seed=0)
    assert (len(train), len(val), len(test)) == (8, 2, 0)
    with pytest.raises(InvalidConfigError) as refused:
        split_episodes(episodes, len(episodes), 0.2, seed=0)
    assert refused.value.field == "test_count"
