# %% [markdown]
# # 04 · Tracking evolution
# The camera's aim point on the cube plane (red circles) and the cube's path (blue squares)
# at the beginning, middle and end of OTR + IQL training (3 episodes each, seed 0), and
# the scripted expert on the same episodes, as the paper's grid.

# %% tags=["parameters"]
profile = "smoke"

# %%

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from env.evaluation import rollout_batch
from env.expert import ExpertConfig, expert_action
from env.seeds import evaluation_seeds
from env.task import TaskConfig
from infra.jsonl import read_jsonl
from pipeline.publish.notebook_inputs import notebook_inputs
from pipeline.publish.report import save_figure

files = notebook_inputs(profile, "04_tracking_evolution")  # notebooks/inputs.toml
run_dir = files["headline.run"]
records = [r for r in read_jsonl(run_dir / "results.jsonl") if "paths_file" in r]
seed = min(r["seed"] for r in records)
stages = sorted({r["step"] for r in records if r["seed"] == seed})
stages = [stages[0], stages[len(stages) // 2], stages[-1]]
n_show = 3

# %%
task = TaskConfig()
config = ExpertConfig()
expert = rollout_batch(lambda o: expert_action(o[0], task, config)[None],
                       evaluation_seeds(seed, n_show)[None], keep_paths=n_show, task=task)

fig, axes = plt.subplots(4, n_show, figsize=(3.3 * n_show, 13), sharex=True, sharey=True)
titles = ["beginning", "middle", "end"]
for row, step in enumerate(stages):
    record = next(r for r in records if r["seed"] == seed and r["step"] == step)
    paths = np.load(run_dir / record["paths_file"])
    for col in range(n_show):
        ax = axes[row, col]
        cube, aim = paths[f"seed{seed}_ep{col}_cube_xy"], paths[f"seed{seed}_ep{col}_aim_xy"]
        ax.plot(cube[:, 0], cube[:, 1], "s", ms=2, color="tab:blue", alpha=0.5)
        ax.plot(aim[:, 0], aim[:, 1], "o", ms=2, color="tab:red", alpha=0.5)
        ax.set_title(f"{titles[row]} (step {step}): {len(cube) - 1} steps, "
                     f"return {record['returns'][col]:.0f}", fontsize=8)
for col in range(n_show):
    ax = axes[3, col]
    path = expert.paths[0][col]
    ax.plot(path["cube_xy"][:, 0], path["cube_xy"][:, 1], "s", ms=2, color="tab:blue", alpha=0.5)
    ax.plot(path["aim_xy"][:, 0], path["aim_xy"][:, 1], "o", ms=2, color="tab:red", alpha=0.5)
    ax.set_title(f"expert: return {expert.returns[0, col]:.0f}", fontsize=8)
for ax in axes.flat:
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
fig.supxlabel("x (m)")
fig.supylabel("y (m)")
save_figure(fig, profile, "tracking_evolution")
