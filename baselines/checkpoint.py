"""Resumable checkpoints of one SB3 run, written at every evaluation.

A checkpoint is three files named by its step (the SB3 model zip, the pickled replay buffer,
and the pickled training env with every RNG state), for a run that standardises its
observations a fourth (`normalizer.json`: the running statistics as plain numbers, kept with
the finished model, which needs them to act), plus `state.json`, which names them and is
written last: replacing `state.json` atomically commits the checkpoint. Restoring it
continues training exactly as if the run had not been interrupted.
"""

from __future__ import annotations

import pickle
import random
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from baselines.run_state import STATE, read_state
from infra.atomic import atomic_open, save_json
from infra.jsonl import read_json
from infra.run import load_or_fail


def _tag(step: int) -> str:
    return f"step{step:09d}"


def _rng_state(model: OffPolicyAlgorithm) -> dict[str, Any]:
    return {
        "torch": torch.get_rng_state(),
        "numpy": np.random.get_state(),  # noqa: NPY002 - SB3 samples with the global RNG
        "python": random.getstate(),
        "action_space": model.action_space.np_random.bit_generator.state,
    }


def _set_rng_state(model: OffPolicyAlgorithm, state: dict[str, Any]) -> None:
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])  # noqa: NPY002
    random.setstate(state["python"])
    model.action_space.np_random.bit_generator.state = state["action_space"]


def normalizer_state(env: VecNormalize) -> dict[str, Any]:
    """The running statistics and settings of a VecNormalize, as plain JSON numbers (float64
    round-trips exactly through JSON)."""
    return {"mean": env.obs_rms.mean.tolist(), "var": env.obs_rms.var.tolist(),
            "count": float(env.obs_rms.count), "clip_obs": float(env.clip_obs),
            "epsilon": float(env.epsilon)}


def with_normalizer(venv: VecEnv, state: dict[str, Any]) -> VecNormalize:
    """`venv` standardised by the statistics of `normalizer_state` (still updated while it
    trains)."""
    env = VecNormalize(venv, norm_obs=True, norm_reward=False, clip_obs=state["clip_obs"],
                       epsilon=state["epsilon"])
    rms = RunningMeanStd(shape=env.obs_rms.mean.shape)
    rms.mean = np.asarray(state["mean"], dtype=np.float64)
    rms.var = np.asarray(state["var"], dtype=np.float64)
    rms.count = float(state["count"])
    if rms.mean.shape != env.obs_rms.mean.shape or rms.var.shape != rms.mean.shape:
        raise ValueError(f"normaliser statistics of shape {rms.mean.shape}, the env's "
                         f"observations have {env.obs_rms.mean.shape}")
    env.obs_rms = rms
    return env


def read_normalizer(path: Path) -> dict[str, Any]:
    """A checkpoint's normaliser statistics; RunError naming the file if they are corrupt."""
    def read() -> dict[str, Any]:
        state = read_json(path)
        if not isinstance(state, dict) or set(state) != {"mean", "var", "count", "clip_obs",
                                                          "epsilon"}:
            raise ValueError("not a checkpoint's normaliser statistics")
        return state

    return load_or_fail(path, "checkpoint normaliser", read)


def save(directory: Path, model: OffPolicyAlgorithm, state: dict[str, Any]) -> None:
    """Write a checkpoint of `model` at `state["step"]` and commit `state` with it.

    Must be called between `learn` calls (the env is then between two steps). Files of
    earlier checkpoints are removed once the new one is committed.
    """
    tag = _tag(int(state["step"]))
    with atomic_open(directory / f"{tag}.model.zip") as handle:
        model.save(handle)
    with atomic_open(directory / f"{tag}.replay.pkl") as handle:
        model.save_replay_buffer(handle)
    env = model.get_env()
    if isinstance(env, VecNormalize):  # its pickle would drop the env it wraps
        save_json(directory / f"{tag}.normalizer.json", normalizer_state(env))
        env = env.venv
    with atomic_open(directory / f"{tag}.extra.pkl") as handle:
        extra = {"env": env, "rng": _rng_state(model)}
        pickle.dump(extra, handle, protocol=pickle.HIGHEST_PROTOCOL)
    save_json(directory / STATE, {**state, "tag": tag})
    for path in directory.glob("step*"):
        if not path.name.startswith(f"{tag}."):
            path.unlink()


def load(directory: Path, algorithm: type[OffPolicyAlgorithm]) -> tuple[OffPolicyAlgorithm, dict]:
    """The model, replay buffer, env and RNG states of the committed checkpoint."""
    state = read_state(directory)
    if state is None:
        raise FileNotFoundError(f"no checkpoint in {directory}")
    tag = state["tag"]
    model_zip = directory / f"{tag}.model.zip"
    replay, extra_pkl = directory / f"{tag}.replay.pkl", directory / f"{tag}.extra.pkl"
    # Without an env, `load` seeds nothing but the global RNGs, which are restored below.
    model = load_or_fail(model_zip, "checkpoint model",
                         lambda: algorithm.load(model_zip, env=None, device="cpu"))
    load_or_fail(replay, "checkpoint replay buffer", lambda: model.load_replay_buffer(replay))

    def read_extra() -> dict[str, Any]:
        with extra_pkl.open("rb") as handle:
            extra = pickle.load(handle)
        if not isinstance(extra, dict) or set(extra) != {"env", "rng"}:
            raise ValueError("not a checkpoint's env and RNG states")
        return extra

    extra = load_or_fail(extra_pkl, "checkpoint env and RNG states", read_extra)
    env = extra["env"]
    normalizer = directory / f"{tag}.normalizer.json"
    if normalizer.exists():
        env = with_normalizer(env, read_normalizer(normalizer))
    model.set_env(env, force_reset=False)
    _set_rng_state(model, extra["rng"])
    return model, state


def normalizer_path(directory: Path) -> Path | None:
    """The normaliser statistics of the committed checkpoint, None for a run without."""
    state = read_state(directory)
    path = None if state is None else directory / f"{state['tag']}.normalizer.json"
    return path if path is not None and path.exists() else None


def model_path(directory: Path) -> Path | None:
    """The model zip of the committed checkpoint."""
    state = read_state(directory)
    return None if state is None else directory / f"{state['tag']}.model.zip"


def drop_training_state(directory: Path) -> None:
    """Keep only the committed model of a finished run (drop replay buffer, env and RNGs)."""
    state = read_state(directory)
    if state is None:
        return
    for part in ("replay.pkl", "extra.pkl"):
        (directory / f"{state['tag']}.{part}").unlink(missing_ok=True)
