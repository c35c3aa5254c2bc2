# %% [markdown]
# # 02 · OTR rewards
# The cost matrix and optimal coupling of one (trajectory, expert) pair, the OTR rewards
# against the true rewards over the unlabeled dataset, and the labelling time.

# %% tags=["parameters"]
profile = "smoke"

# %%
import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from scipy import stats

from otr.config import OTRConfig
from otr.labelling import pair_coupling
from pipeline.publish.notebook_inputs import notebook_inputs
from pipeline.publish.report import save_figure, save_table

files = notebook_inputs(profile, "02_otr_rewards")  # notebooks/inputs.toml
data = np.load(files["headline.labels"])
experts = np.load(files["headline.experts"])
meta = json.loads(files["headline.label_stats"].read_text())
config = OTRConfig(**meta["config"])  # the labeller's own settings
ids, exp_ids = data["episode_ids"], experts["episode_ids"]

# %% [markdown]
# ## One pair: cost matrix and coupling
# A mediocre trajectory (the one with the median true return) against the expert OTR chose
# for it, solved with the labeller's settings (cost, epsilon, iterations, atoms).

# %%
returns = np.bincount(ids, weights=data["env_rewards"])
episode = int(np.argsort(returns)[len(returns) // 2])
expert = int(data["expert_index"][episode])  # into the experts in order of appearance
expert_runs = [experts["observations"][exp_ids == e] for e in dict.fromkeys(exp_ids.tolist())]
cost, plan = pair_coupling(data["observations"][ids == episode], expert_runs, expert, config)

fig, axes = plt.subplots(1, 3, figsize=(14, 4))
im = axes[0].imshow(cost, aspect="auto", cmap="viridis")
axes[0].set_title(f"{config.cost} cost C")
fig.colorbar(im, ax=axes[0])
axes[1].imshow(np.log10(plan + 1e-12), aspect="auto", cmap="magma", vmin=-8)
axes[1].set_title("coupling P* (log10)")
for ax in axes[:2]:
    ax.set_xlabel("expert step")
    ax.set_ylabel("trajectory step")
rows = data["rewards"][ids == episode]
axes[2].plot(rows, label="OTR reward")
axes[2].plot(data["env_rewards"][ids == episode] * 5, label="true reward × 5", alpha=0.7)
axes[2].set_xlabel("trajectory step")
axes[2].legend()
axes[2].set_title(f"episode {episode} vs expert {expert}")
save_figure(fig, profile, "otr_pair")

# %% [markdown]
# ## OTR reward vs true reward

# %%
otr_returns = np.bincount(ids, weights=data["rewards"])
lengths = np.bincount(ids)
fig, axes = plt.subplots(1, 2, figsize=(11, 4))
axes[0].scatter(data["env_rewards"], data["rewards"], s=2, alpha=0.2, rasterized=True)
axes[0].set_xlabel("true reward per step")
axes[0].set_ylabel("OTR reward per step")
axes[1].scatter(returns / 500, otr_returns / 500, c=lengths, s=20, cmap="viridis")
axes[1].set_xlabel("true normalised return")
axes[1].set_ylabel("OTR return / 500")
save_figure(fig, profile, "otr_vs_true")

per_step = stats.pearsonr(data["env_rewards"], data["rewards"])[0]
per_episode = stats.spearmanr(returns, otr_returns)[0]
rows = [
    ("transitions", len(ids)),
    ("trajectories", len(returns)),
    ("experts", int(exp_ids.max()) + 1),
    ("Pearson r, per step", f"{per_step:.3f}"),
    ("Spearman ρ, per episode return", f"{per_episode:.3f}"),
    ("OTR reward range", f"{data['rewards'].min():.3f}–{data['rewards'].max():.3f}"),
    ("labelling time (s)", f"{meta['timing_s']['label']:.1f}"),
]
save_table(["quantity", "value"], rows, profile, "otr_summary")
rows

# %% [markdown]
# ## Diagnostics of every set of labels
# Pearson per step and Spearman per episode return against the true reward; the R² of the
# episode return on the episode length (1: the labels reward survival only); the spread of
# the per-step labels within full-length episodes relative to the true reward's, both scaled
# to the same return range (0: no information beyond survival).

# %%
from pipeline.analysis.tables import DIAGNOSTICS_HEADER, diagnostics_rows

summary = json.loads(files["summary"].read_text())
diagnostics = diagnostics_rows(summary)
save_table(DIAGNOSTICS_HEADER, diagnostics, profile, "label_diagnostics")
diagnostics
