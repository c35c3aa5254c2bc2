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
from pipeline.grid import load_grid
from pipeline.report import save_table
from pipeline.tables import COMPARISON_HEADER, comparison_rows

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
from pipeline.tables import CONTROLS_HEADER, regime_control_rows

controls = regime_control_rows(summary, load_grid())
save_table(["dataset", *CONTROLS_HEADER], controls, profile, "otr_vs_controls")
controls
