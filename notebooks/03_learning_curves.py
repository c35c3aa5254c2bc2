# %% [markdown]
# # 03 · Learning curves of OTR + IQL
# Evaluation return and episode length against training step: mean ± 1 std over seeds (as
# the paper's figure), with the IQM and its 95 % bootstrap CI reported as well.

# %% tags=["parameters"]
profile = "smoke"

# %%
import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from scipy import stats

from infra.paths import results_dir
from pipeline.analysis.stats import summarise
from pipeline.grid.experiments import load_grid
from pipeline.publish.report import save_figure, save_table

summary = json.loads((results_dir(profile) / "summary.json").read_text())
group = summary["groups"][load_grid().roles["headline"]]
curve = group["curve"]
steps = np.array(curve["steps"])
per_seed = np.array(group["curve_per_seed"]) * 500  # return = normalised return × 500

# %%
fig, axes = plt.subplots(1, 2, figsize=(12, 4))
mean, std = np.array(curve["mean"]) * 500, np.array(curve["std"]) * 500
axes[0].plot(steps, mean, color="tab:purple", label="mean over seeds")
axes[0].fill_between(steps, mean - std, mean + std, color="tab:purple", alpha=0.25,
                     label="± 1 std")
axes[0].plot(steps, np.array(curve["iqm"]) * 500, "--", color="k", lw=1, label="IQM")
axes[0].set_ylabel("evaluation return (max 500)")
lm, ls = np.array(curve["length_mean"]), np.array(curve["length_std"])
axes[1].plot(steps, lm, color="tab:blue")
axes[1].fill_between(steps, lm - ls, lm + ls, color="tab:blue", alpha=0.25)
axes[1].set_ylabel("episode length (max 500)")
for ax in axes:
    ax.set_xlabel("training step")
    ax.grid(alpha=0.3)
axes[0].legend()
fig.suptitle(f"OTR + IQL, 10 demos, {len(group['seeds'])} seeds, "
             f"{group['episodes_per_evaluation']} episodes per evaluation")
save_figure(fig, profile, "learning_curves")

# %%
rows = []
for j, step in enumerate(steps):
    s = summarise(per_seed[:, j] / 500)
    rows.append((int(step), f"{s['mean']:.3f} ± {s['std']:.3f}",
                 f"{s['iqm']:.3f} [{s['iqm_ci_low']:.3f}, {s['iqm_ci_high']:.3f}]"
                 if s["iqm_ci_low"] is not None else f"{s['iqm']:.3f} (no interval)",
                 f"{curve['length_mean'][j]:.0f}"))
save_table(["step", "normalised return, mean ± std", "IQM [95 % CI]", "mean length"], rows,
           profile, "learning_curve")
rows

# %% [markdown]
# ## OTR + IQL next to the online baselines
# Offline learners are plotted against gradient steps, online learners against environment
# steps (one gradient step per environment step in SB3's setting here): the two axes are
# not the same budget, so they are kept apart. Only the groups of our task trained on the
# one headline dataset: the authors' task has another reward scale (notebook 06), and the
# regime groups' runs are dataset replicates (notebook 07).

# %%
fig, axes = plt.subplots(1, 2, figsize=(12, 4), sharey=True)
panels = (("offline", "gradient steps", axes[0]), ("online", "environment steps", axes[1]))
for kind, xlabel, ax in panels:
    for g in summary["groups"].values():
        if g.get("kind") != kind or g.get("task") != "square" or "replicates" in g:
            continue
        c = g["curve"]
        steps_k, mean_k = np.array(c["steps"]), np.array(c["mean"])
        per = np.array(g["curve_per_seed"])
        n = per.shape[0]
        half = (stats.t.ppf(0.975, n - 1) * per.std(0, ddof=1) / np.sqrt(n)) if n > 1 else 0
        ax.plot(steps_k, mean_k, label=f"{g['label']} ({n} seeds)")
        ax.fill_between(steps_k, mean_k - half, mean_k + half, alpha=0.2)
    ax.set_xlabel(xlabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
axes[0].set_ylabel("normalised return")
fig.suptitle("Mean over training seeds with a t-based 95 % CI (over training seeds)")
save_figure(fig, profile, "learning_curves_online")
