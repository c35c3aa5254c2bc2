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
import jax.numpy as jnp
import matplotlib.pyplot as plt
import numpy as np
from scipy import stats

from infra.paths import data_dir, results_dir
from otr.costs import cosine
from otr.problem import make_problem
from otr.sinkhorn import Sinkhorn, coupling
from pipeline.experiments import load_grid
from pipeline.report import save_figure, save_table

headline = load_grid().group("otr10")
data = np.load(data_dir(profile) / headline.dataset / f"labels-{headline.labeller}.npz")
experts = np.load(data_dir(profile) / headline.dataset / "experts.npz")
meta = json.loads((results_dir(profile) / "labels" / headline.dataset
                   / f"{headline.labeller}.json").read_text())
ids, exp_ids = data["episode_ids"], experts["episode_ids"]

# %% [markdown]
# ## One pair: cost matrix and coupling
# A mediocre trajectory (the one with the median true return) against the expert OTR chose
# for it.

# %%
returns = np.bincount(ids, weights=data["env_rewards"])
episode = int(np.argsort(returns)[len(returns) // 2])
expert = int(data["expert_index"][episode])
x = jnp.asarray(data["observations"][ids == episode])[None]
y = jnp.asarray(experts["observations"][exp_ids == expert])[None]
cost = cosine(x, y)
problem = make_problem(cost, jnp.ones(x.shape[:2], bool), jnp.ones(y.shape[:2], bool), 0.01)
solution = Sinkhorn(iterations=100)(problem)
plan = np.asarray(coupling(problem, solution.f, solution.g))[0]

fig, axes = plt.subplots(1, 3, figsize=(14, 4))
im = axes[0].imshow(np.asarray(cost[0]), aspect="auto", cmap="viridis")
axes[0].set_title("cosine cost C")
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
from pipeline.tables import DIAGNOSTICS_HEADER, diagnostics_rows

summary = json.loads((results_dir(profile) / "summary.json").read_text())
diagnostics = diagnostics_rows(summary)
save_table(DIAGNOSTICS_HEADER, diagnostics, profile, "label_diagnostics")
diagnostics
