# %% [markdown]
# # 06 · Comparison table
# Final normalised return (return / 500) of every method under one evaluation protocol,
# with the paper's numbers beside ours. Gradient steps (offline) and environment steps
# (online) are separate columns.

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
# ## What the OTR labels add over the controls
# OTR + IQL (10 demos, 1 demo, and the ablation on standardised atoms) minus each control
# trained exactly like it on the same data: the constant reward (survival only), BC (no
# reward) and the true reward (the upper reference). 95 % CIs over
# training seeds, one dataset seed.

# %%
from pipeline.tables import CONTROLS_HEADER, control_rows

controls = [row for method in ("otr10", "otr1", "otr10_std")
            for row in control_rows(summary, method, ["constant", "bc", "true_reward"])]
save_table(CONTROLS_HEADER, controls, profile, "otr_vs_controls")
controls
