# %% [markdown]
# # 07 · Dataset regimes
# The unlabeled data decides how much a reward can matter: on data as good as the
# demonstrations, imitation already suffices. Each regime of experiments.toml is collected
# several times with independent seeds (dataset replicates); every regime group trains on
# each replicate, so the intervals here are over dataset seeds.

# %% tags=["parameters"]
profile = "smoke"

# %%
import json

import matplotlib.pyplot as plt
import numpy as np

from infra.paths import results_dir
from pipeline.analysis.tables import (
    DATASET_HEADER,
    dataset_rows,
    regime_cells,
    regime_datasets,
    regime_rows,
)
from pipeline.grid.experiments import load_grid
from pipeline.publish.report import save_figure, save_table

summary = json.loads((results_dir(profile) / "summary.json").read_text())
grid = load_grid()
regimes = regime_datasets(grid, summary)

# %% [markdown]
# ## Return distribution of each regime
# Normalised return (return / 500) of every unlabeled trajectory, pooled over the regime's
# dataset replicates, next to the regimes' demonstrations. The table lists every replicate.

# %%
fig, ax = plt.subplots(figsize=(7, 3.2))
pooled, experts = [], []
for dataset in regimes:
    parts = [p for name, p in summary["datasets"].items()
             if name == dataset or name.startswith(f"{dataset}-r")]
    pooled.append([v for p in parts for v in p["unlabeled"]])
    experts += [v for p in parts for v in p["experts"]]
ax.boxplot([*pooled, experts], whis=(5, 95), showfliers=False)
for i, values in enumerate([*pooled, experts], 1):
    jitter = np.random.default_rng(i).uniform(-0.15, 0.15, len(values))
    ax.scatter(i + jitter, values, s=4, alpha=0.4, color="C0")
ax.set_xticks(range(1, len(regimes) + 2),
              [d.removeprefix("square-") for d in regimes] + ["demonstrations"])
ax.set_ylabel("normalised return")
ax.set_title("Unlabeled trajectories per regime (all replicates)")
save_figure(fig, profile, "regime_returns")
save_table(DATASET_HEADER, dataset_rows(summary), profile, "regime_datasets")
dataset_rows(summary)

# %% [markdown]
# ## Method × regime
# Final normalised return, mean [95 % t CI over dataset seeds]; in the standard profile each
# replicate trains its own seed and is evaluated on its own episodes (`distinct_seeds`).

# %%
header, rows = regime_rows(summary, grid)
save_table(header, rows, profile, "method_by_regime")

cells = regime_cells(summary, grid)
fig, ax = plt.subplots(figsize=(7, 3.2))
width = 0.8 / max(len(cells), 1)
for m, (label, by) in enumerate(cells.items()):
    x = np.arange(len(regimes)) + (m - (len(cells) - 1) / 2) * width
    mean = np.array([by[d]["mean"] if d in by else np.nan for d in regimes])
    low = np.array([by[d]["mean_ci_low"] if d in by and by[d]["mean_ci_low"] is not None
                    else np.nan for d in regimes])
    high = np.array([by[d]["mean_ci_high"] if d in by and by[d]["mean_ci_high"] is not None
                     else np.nan for d in regimes])
    ax.bar(x, mean, width, label=label)
    ax.errorbar(x, mean, yerr=[mean - low, high - mean], fmt="none", color="k", lw=0.8)
ax.set_xticks(range(len(regimes)), [d.removeprefix("square-") for d in regimes])
ax.set_ylabel("final normalised return")
ax.set_ylim(0, 1)
ax.legend(fontsize=7, ncol=2, loc="lower left")
ax.set_title("Method × regime (95 % t CI over dataset seeds)")
save_figure(fig, profile, "method_by_regime")
rows
