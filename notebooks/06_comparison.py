# %% [markdown]
# # 06 · Comparison table
# Final normalised return (return / 500) of every method under one evaluation protocol,
# with the paper's numbers beside ours.

# %% tags=["parameters"]
profile = "smoke"

# %%
import json

from infra.paths import results_dir
from pipeline.grid import load_grid
from pipeline.report import save_table

summary = json.loads((results_dir(profile) / "summary.json").read_text())
PAPER = {"otr10": "0.81 ± 0.08 (250k steps)", "sac": "0.79 ± 0.08 (100k, cited)",
         "ddpg": "0.67 ± 0.08 (100k, cited; 0.76 in text)"}
ORDER = [g.name for g in load_grid().groups]  # experiments.toml order

rows = []
for name in ORDER:
    g = summary["groups"].get(name)
    if g is None:
        continue
    f = g["final"]
    rows.append((g["label"], f["n"], g["final_step"], f"{f['mean']:.3f} ± {f['std']:.3f}",
                 f"{f['iqm']:.3f} [{f['iqm_ci_low']:.3f}, {f['iqm_ci_high']:.3f}]",
                 f"{g['final_full_length']:.2f}", PAPER.get(name, "–")))
save_table(["method", "seeds", "steps", "mean ± std", "IQM [95 % CI]", "500-step episodes",
            "paper"], rows, profile, "comparison")
rows
