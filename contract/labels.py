"""Reward labels of an unlabeled dataset that are not OTR's, and diagnostics of any labels.

* `constant_labels`: every step rewarded `value` (a survival-only control: the episode
  return is then its length times `value`).
* `label_diagnostics`: what a set of labels carries beyond survival, measured against the
  dataset's true reward: Pearson/Spearman correlation per step and per episode return, the
  R² of the episode return on the episode length (near 1 means the labels reward survival
  only), and the spread of the per-step labels within full-length episodes relative to the
  true reward's spread (after scaling both to the same episode-return range, as IQL does).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy import stats

from contract.dataset import episode_lengths, episode_slices, episode_totals


def constant_labels(arrays: dict[str, np.ndarray], value: float) -> dict[str, np.ndarray]:
    """The dataset with `rewards` = `value` at every step (float32)."""
    out = dict(arrays)
    out["rewards"] = np.full(len(arrays["episode_ids"]), value, dtype=np.float32)
    return out


def correlation(x: np.ndarray, y: np.ndarray) -> dict[str, float | None]:
    """Pearson and Spearman correlation of x and y; None where it is undefined (fewer than
    three points, a constant side, or a non-finite result)."""
    if x.size < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return {"pearson": None, "spearman": None}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        values = (stats.pearsonr(x, y)[0], stats.spearmanr(x, y)[0])
    pearson, spearman = (float(v) if math.isfinite(v) else None for v in values)
    return {"pearson": pearson, "spearman": spearman}


def label_diagnostics(rewards: np.ndarray, env_rewards: np.ndarray, episode_ids: np.ndarray,
                      max_steps: int = 500) -> dict[str, object]:
    """Diagnostics of `rewards` against the true `env_rewards` (see the module docstring)."""
    rewards = np.asarray(rewards, dtype=np.float64)
    env = np.asarray(env_rewards, dtype=np.float64)
    returns, true_returns = episode_totals(rewards, episode_ids), episode_totals(env, episode_ids)
    lengths = episode_lengths(episode_ids).astype(np.float64)

    def r2_on_length(values: np.ndarray) -> float | None:
        if np.ptp(lengths) == 0 or np.ptp(values) == 0:
            return None
        return float(stats.pearsonr(lengths, values)[0] ** 2)

    full = [s for s in episode_slices(episode_ids) if s.stop - s.start >= max_steps]
    spread = None
    if full and np.ptp(returns) > 0 and np.ptp(true_returns) > 0:
        scale, true_scale = 1.0 / np.ptp(returns), 1.0 / np.ptp(true_returns)
        ours = np.mean([np.std(rewards[s] * scale) for s in full])
        true = np.mean([np.std(env[s] * true_scale) for s in full])
        spread = float(ours / true) if true > 0 else None
    return {
        "per_step": correlation(rewards, env),
        "per_episode_return": correlation(returns, true_returns),
        "return_on_length_r2": r2_on_length(returns),
        "true_return_on_length_r2": r2_on_length(true_returns),
        "within_episode_spread_vs_true": spread,
        "full_length_episodes": len(full),
        "reward_min": float(rewards.min()),
        "reward_max": float(rewards.max()),
        "reward_mean": float(rewards.mean()),
    }
