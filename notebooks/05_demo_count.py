# %% [markdown]
# # 05 · One versus ten expert demonstrations

# %% tags=["parameters"]
profile = "smoke"

# %%
import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from infra.paths import results_dir
from pipeline.analysis.stats import difference_ci
from pipeline.grid.experiments import load_grid
from pipeline.publish.report import save_figure, save_table

summary = json.loads((results_dir(profile) / "summary.json").read_text())
roles = load_grid().roles
groups = {"10 demos": summary["groups"][roles["headline"]],
          "1 demo": summary["groups"][roles["one_demo"]]}

# %%
fig, ax = plt.subplots(figsize=(7, 4))
for (name, g), color in zip(groups.items(), ["tab:purple", "tab:blue"], strict=True):
    steps = np.array(g["curve"]["steps"])
    mean, std = np.array(g["curve"]["mean"]) * 500, np.array(g["curve"]["std"]) * 500
    ax.plot(steps, mean, color=color, label=name)
    ax.fill_between(steps, mean - std, mean + std, color=color, alpha=0.2)
ax.set_xlabel("training step")
ax.set_ylabel("evaluation return (max 500)")
ax.grid(alpha=0.3)
ax.legend()
save_figure(fig, profile, "demo_count")

# %%
rows = []
for name, g in groups.items():
    f = g["final"]
    rows.append((name, f["n"], f"{f['mean']:.3f} ± {f['std']:.3f}",
                 f"[{f['mean_ci_low']:.3f}, {f['mean_ci_high']:.3f}]"))
a, b = groups["10 demos"], groups["1 demo"]
diff, low, high, method = difference_ci(a["final_per_seed"], b["final_per_seed"], a["seeds"],
                                        b["seeds"])
rows.append(("10 − 1", "", f"{diff:+.3f}", f"[{low:+.3f}, {high:+.3f}] ({method})"))
save_table(["demos", "seeds", "final normalised return, mean ± std",
            "95 % CI over training seeds (t)"], rows, profile, "demo_count")
rows
