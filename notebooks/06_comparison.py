# %% [markdown]
# # 06 · Comparison table
# Final normalised return (return / 500) of every method on our task under one evaluation
# protocol, with the paper's numbers (on SurRoL's reward scale) beside ours. Gradient steps
# (offline) and environment steps (online) are separate columns.

# %% tags=["parameters"]
profile = "smoke"

# %%
import json

from infra.paths import results_dir
from pipeline.analysis.tables import COMPARISON_HEADER, comparison_rows
from pipeline.grid.experiments import load_grid
from pipeline.publish.report import save_table

summary = json.loads((results_dir(profile) / "summary.json").read_text())
rows = comparison_rows(summary, load_grid())
save_table(COMPARISON_HEADER, rows, profile, "comparison")
rows

# %% [markdown]
# ## The authors' task, on SurRoL's reward scale
# The same methods on the authors' configuration (their square, SurRoL's reward, termination,
# oracle and observation): the scale of the paper's Table 2, so its numbers stand beside
# ours here. Scores use this task's own zero-action and oracle groups. Fewer seeds than on
# our task (the profile's `authors` budgets).

# %%
authors_rows = comparison_rows(summary, load_grid(), task="authors")
save_table(COMPARISON_HEADER, authors_rows, profile, "comparison_authors")
authors_rows

# %% [markdown]
# ## What the OTR labels add over the controls
# For every dataset regime, each OTR + IQL group minus each control trained exactly like it
# on the same data: the constant reward (survival only), BC (no reward) and the true reward
# (the upper reference). 95 % CIs over the units in the second column: training seeds for
# the groups trained on one dataset, dataset seeds for the regime groups (paired by dataset).
# Pairs on different units are not compared.

# %%
from pipeline.analysis.tables import CONTROLS_HEADER, regime_control_rows

controls = regime_control_rows(summary, load_grid())
save_table(["dataset", *CONTROLS_HEADER], controls, profile, "otr_vs_controls")
controls

# %% [markdown]
# The same differences at a glance: one row per OTR group and control, the difference in
# score points (0 = zero action, 100 = expert, on its dataset's task) with its 95 % CI over
# the units named in the table; the dotted lines are the claims' fixed margin of ± 4 points.

# %%
import matplotlib.pyplot as plt

from pipeline.analysis.tables import regime_control_differences
from pipeline.publish.report import save_figure

differences = [d for d in regime_control_differences(summary, load_grid())
               if d["points"] is not None]
fig, ax = plt.subplots(figsize=(7.0, 0.24 * len(differences) + 1.2))
for y, d in enumerate(differences):
    point, low, high = d["points"]
    colour = {"square-mixed-v1": "C0", "square-medium-v1": "C1", "square-low-v1": "C2",
              "square-replay-v1": "C3"}.get(d["dataset"], "C4")
    if low is not None and high is not None:
        ax.plot([low, high], [y, y], color=colour, lw=1.5)
    ax.plot(point, y, "o", color=colour, ms=4)
ax.axvline(0, color="k", lw=0.8)
for m in (-4, 4):
    ax.axvline(m, color="grey", ls=":", lw=0.8)
ax.set_yticks(range(len(differences)))
def unit_text(units: str) -> str:
    return units.replace(" training seeds", " seeds").replace(" dataset seeds", " datasets")


ax.set_yticklabels([f"{d['method']} − {d['control']} ({unit_text(d['units'])})"
                    for d in differences], fontsize=7)
ax.invert_yaxis()
ax.set_xlabel("OTR + IQL minus control, score points (95 % CI over the units); colour: "
              "dataset (blue mixed, orange medium, green low, red replay, purple authors')",
              fontsize=7)
fig.tight_layout()
save_figure(fig, profile, "otr_vs_controls")
plt.close(fig)
