"""The flat-array API: episode boundaries in, rewards aligned with transitions out."""

from __future__ import annotations

import numpy as np
import pytest
from otr_synth import make_episodes

from otr import OTRConfig, compute_rewards, label_dataset
from otr.episodes import episode_slices
from otr.validation import InputError

CFG = OTRConfig(pad_multiple=32)


def test_label_dataset_aligns_with_episodes(rng: np.random.Generator) -> None:
    data = make_episodes(rng, [30, 4, 17, 1])
    experts = make_episodes(rng, [30, 22])
    data["episode_ids"] = np.repeat(np.array([7, 3, 9, 2]), [30, 4, 17, 1])
    out = label_dataset(data["observations"], data["episode_ids"], experts["observations"],
                        experts["episode_ids"], CFG)
    assert out.rewards.shape == (52,) and out.rewards.dtype == np.float32
    np.testing.assert_array_equal(out.episode_index, [7, 3, 9, 2])
    assert out.expert_index.shape == (4,) and out.scores.shape == (4, 2)
    per_episode = compute_rewards(
        [data["observations"][s] for s in episode_slices(data["episode_ids"])],
        [experts["observations"][:30], experts["observations"][30:]], CFG)
    np.testing.assert_array_equal(out.rewards, np.concatenate(per_episode.rewards))


def test_episode_ids_must_be_contiguous() -> None:
    with pytest.raises(InputError, match="not contiguous"):
        episode_slices(np.array([0, 0, 1, 1, 0]))
    with pytest.raises(InputError, match="zero-length"):
        episode_slices(np.array([], np.int64))
    assert episode_slices(np.array([5, 5, 2])) == [slice(0, 2), slice(2, 3)]


def test_label_dataset_rejects_mismatched_dimensions(rng: np.random.Generator) -> None:
    data = make_episodes(rng, [5, 6], dim=6)
    experts = make_episodes(rng, [5], dim=4)
    with pytest.raises(InputError, match="dimension"):
        label_dataset(data["observations"], data["episode_ids"], experts["observations"],
                      experts["episode_ids"], CFG)
    with pytest.raises(InputError, match="episode_ids.*has shape"):
        label_dataset(data["observations"], data["episode_ids"][:-1], data["observations"],
                      data["episode_ids"], CFG)
