# %% [markdown]
# # 01 · The ActiveTrack replica
# The SAPIEN scene and endoscope view, the paper's three tracking scenarios with their
# rewards, and the quality of the generated datasets.

# %% tags=["parameters"]
profile = "smoke"

# %%
import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from env import geometry as geo
from env.batched import BatchedActiveTrack
from env.scene import SceneRenderer
from env.seeds import evaluation_seeds
from env.task import TaskConfig, reward
from pipeline.grid.experiments import load_grid
from pipeline.publish.notebook_inputs import notebook_inputs
from pipeline.publish.report import save_figure, save_table

task = TaskConfig()
seed = int(evaluation_seeds(0, 1)[0])
sim = BatchedActiveTrack(1, task)
sim.reset(np.array([seed]))
renderer = SceneRenderer(task, image_size=256)

# %% [markdown]
# ## The scene and the endoscope view

# %%
fig, axes = plt.subplots(1, 2, figsize=(10, 4), gridspec_kw={"width_ratios": [4 / 3, 1]})
axes[0].imshow(renderer.third_person_rgb(sim, 0, 640, 480))
axes[0].set_title("third-person view")
axes[1].imshow(renderer.endoscope_rgb(sim, 0))
axes[1].set_title("endoscope view (start pose)")
for ax in axes:
    ax.axis("off")
save_figure(fig, profile, "scene")

# %% [markdown]
# ## Three tracking scenarios
# (a) the cube centred and the horizon level: reward exactly 1; (b) in view but off
# centre: reward below 1; (c) out of view: the episode would end, and the reward (from the
# projected position) drops far below.

# %%
cube = sim.cube_position()
rotation0 = geo.camera_rotation(geo.joints_looking_at(cube))
right = rotation0[:, :, 0]
targets = {
    "(a) centred": cube,
    "(b) off centre": cube + 0.18 * right + np.array([[0.12, 0.0, 0.0]]),
    "(c) out of view": cube + 0.65 * right,
}
fig, axes = plt.subplots(1, 3, figsize=(12, 4.3))
scenario_rows = []
for ax, (name, point) in zip(axes, targets.items(), strict=True):
    sim.joints = geo.joints_looking_at(point)
    state = sim.observe()
    r = float(reward(state["uv"], state["theta"], task.misorientation_weight)[0])
    ax.imshow(renderer.endoscope_rgb(sim, 0))
    ax.axis("off")
    u, v = state["uv"][0]
    ax.set_title(f"{name}\nreward {r:.3f}, (u, v) = ({u:.2f}, {v:.2f})")
    scenario_rows.append((name, f"{u:.3f}", f"{v:.3f}", bool(state["in_view"][0]), f"{r:.3f}"))
save_figure(fig, profile, "tracking_scenarios")
save_table(["scenario", "u", "v", "in view", "reward"], scenario_rows, profile, "scenarios")
scenario_rows

# %% [markdown]
# ## Dataset quality
# Normalised return (return / 500) of every expert demonstration and unlabeled trajectory.

# %%
files = notebook_inputs(profile, "01_environment")  # notebooks/inputs.toml
dataset = load_grid().role("headline").dataset
experts = json.loads(files["headline.experts_sidecar"].read_text())
unlabeled = json.loads(files["headline.unlabeled_sidecar"].read_text())
names = [b["name"] for b in unlabeled["behaviour"]]
groups = list(dict.fromkeys(names))
scores = np.array(unlabeled["normalized_returns"])
lengths = np.array(unlabeled["lengths"])

fig, ax = plt.subplots(figsize=(9, 3.8))
for i, group in enumerate(groups):
    mask = np.array([n == group for n in names])
    ax.scatter(scores[mask], np.full(mask.sum(), i), s=18, alpha=0.7)
ax.scatter(experts["normalized_returns"], np.full(len(experts["lengths"]), len(groups)),
           s=18, color="k")
ax.set_yticks(range(len(groups) + 1), groups + ["expert demos"])
ax.set_xlabel("normalised return")
ax.set_xlim(-0.02, 1.0)
ax.grid(axis="x", alpha=0.3)
save_figure(fig, profile, "dataset_quality")

rows = []
for group in groups:
    mask = np.array([n == group for n in names])
    s = scores[mask]
    rows.append((group, int(mask.sum()), f"{s.mean():.2f}", f"{s.min():.2f}–{s.max():.2f}",
                 f"{lengths[mask].mean():.0f}"))
e = np.array(experts["normalized_returns"])
rows.append(("expert demos", len(e), f"{e.mean():.2f}", f"{e.min():.2f}–{e.max():.2f}",
             f"{np.mean(experts['lengths']):.0f}"))
save_table(["behaviour", "episodes", "mean", "range", "mean length"], rows, profile, "dataset")
rows
