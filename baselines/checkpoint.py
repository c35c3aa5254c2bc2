"""Resumable checkpoints of one SB3 run, written at every evaluation, that load no code.

A checkpoint is named by its step: `model.zip` (SB3's own archive, of which a resume reads
only the tensors, loaded with torch's `weights_only`) or, for an sbx model, `model.msgpack`
(its JAX train states, optimiser states and random keys, flax's msgpack serialisation of
plain arrays), `training.json` and `training.npz`
(the replay buffer, the training env's wrappers and simulator, the model's counters and every
RNG state, as plain data: see baselines.plain_state) and, for a run that standardises its
observations, `normalizer.json` (the running statistics as plain numbers, kept with the
finished model, which needs them to act). `state.json` names them and is written last:
replacing it atomically commits the checkpoint. Restoring it onto a model freshly built from
the run's settings continues training exactly as if the run had not been interrupted.

Nothing is unpickled: SB3's `load` would unpickle the archive's `data` part (cloudpickled
classes and schedules), so a resume never calls it, and a checkpoint in the older pickled
layout (`replay.pkl`, `extra.pkl`) is refused.
"""

from __future__ import annotations

import random
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.save_util import load_from_zip_file
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from baselines.plain_state import ArrayStore, decode, encode, object_state, restore_object
from baselines.run_state import STATE, read_state
from infra.atomic import atomic_open, save_json
from infra.jsonl import read_json
from infra.run import AFRESH, RunError, load_or_fail

TRAINING_FORMAT = 1
PICKLED_PARTS = ("replay.pkl", "extra.pkl")  # an older layout, never loaded
TRAINING_PARTS = ("training.json", "training.npz")
MODEL_PARTS = ("model.zip", "model.msgpack")  # SB3 (torch), sbx (JAX)


def is_jax(model: OffPolicyAlgorithm) -> bool:
    """Whether `model` is an sbx model (its networks are JAX train states)."""
    return hasattr(model.policy, "actor_state")


def _jax_parts(model: OffPolicyAlgorithm) -> dict[str, Any]:
    """The JAX state of an sbx model: train states (parameters, targets, optimiser states)
    and random keys, under fixed names."""
    policy = model.policy
    parts = {"actor_state": policy.actor_state, "qf_state": policy.qf_state,
             "key": model.key, "policy_key": policy.key, "noise_key": policy.noise_key}
    if hasattr(model, "ent_coef_state"):
        parts["ent_coef_state"] = model.ent_coef_state
    return parts


def _set_jax_parts(model: OffPolicyAlgorithm, parts: dict[str, Any]) -> None:
    policy = model.policy
    policy.actor_state, policy.qf_state = parts["actor_state"], parts["qf_state"]
    model.key, policy.key, policy.noise_key = parts["key"], parts["policy_key"], parts["noise_key"]
    if "ent_coef_state" in parts:
        model.ent_coef_state = parts["ent_coef_state"]


def _save_jax(handle: Any, model: OffPolicyAlgorithm) -> None:
    from flax import serialization

    handle.write(serialization.to_bytes(_jax_parts(model)))


def _load_jax(model: OffPolicyAlgorithm, path: Path) -> None:
    """The saved JAX state onto `model` (built from the run's settings); ValueError if its
    structure, shapes or dtypes differ from the model's."""
    import jax
    from flax import serialization

    template = _jax_parts(model)
    restored = serialization.from_bytes(template, path.read_bytes())

    def layout(tree: Any) -> Any:
        return jax.tree_util.tree_map(lambda a: (np.shape(a), np.asarray(a).dtype.kind), tree)

    want, got = layout(template), layout(restored)
    if want != got:
        raise ValueError("the saved networks do not fit the run's model")
    _set_jax_parts(model, restored)


def _tag(step: int) -> str:
    return f"step{step:09d}"


def _rng_state(model: OffPolicyAlgorithm) -> dict[str, Any]:
    return {
        "torch": torch.get_rng_state().numpy(),
        "numpy": np.random.get_state(),  # noqa: NPY002 - SB3 samples with the global RNG
        "python": random.getstate(),
        "action_space": model.action_space.np_random.bit_generator.state,
    }


def _set_rng_state(model: OffPolicyAlgorithm, state: dict[str, Any]) -> None:
    torch.set_rng_state(torch.from_numpy(np.asarray(state["torch"], np.uint8)))
    mt, key, pos, has_gauss, cached = state["numpy"]
    np.random.set_state((str(mt), np.asarray(key, np.uint32), int(pos), int(has_gauss),  # noqa: NPY002
                         float(cached)))
    version, internal, gauss = state["python"]
    random.setstate((int(version), tuple(int(x) for x in internal), gauss))
    model.action_space.np_random.bit_generator.state = state["action_space"]


def normalizer_state(env: VecNormalize) -> dict[str, Any]:
    """The running statistics and settings of a VecNormalize, as plain JSON numbers (float64
    round-trips exactly through JSON)."""
    return {"mean": env.obs_rms.mean.tolist(), "var": env.obs_rms.var.tolist(),
            "count": float(env.obs_rms.count), "clip_obs": float(env.clip_obs),
            "epsilon": float(env.epsilon)}


def restore_normalizer(env: VecNormalize, state: dict[str, Any]) -> None:
    """Give `env` the statistics of `normalizer_state` (still updated while it trains);
    ValueError if they do not fit it."""
    rms = RunningMeanStd(shape=env.obs_rms.mean.shape)
    rms.mean = np.asarray(state["mean"], dtype=np.float64)
    rms.var = np.asarray(state["var"], dtype=np.float64)
    rms.count = float(state["count"])
    if rms.mean.shape != env.obs_rms.mean.shape or rms.var.shape != rms.mean.shape:
        raise ValueError(f"normaliser statistics of shape {rms.mean.shape}, the env's "
                         f"observations have {env.obs_rms.mean.shape}")
    if (float(state["clip_obs"]), float(state["epsilon"])) != (env.clip_obs, env.epsilon):
        raise ValueError("normaliser settings differ from the run's")
    env.obs_rms = rms


def read_normalizer(path: Path) -> dict[str, Any]:
    """A checkpoint's normaliser statistics; RunError naming the file if they are corrupt."""
    def read() -> dict[str, Any]:
        state = read_json(path)
        if not isinstance(state, dict) or set(state) != {"mean", "var", "count", "clip_obs",
                                                          "epsilon"}:
            raise ValueError("not a checkpoint's normaliser statistics")
        return state

    return load_or_fail(path, "checkpoint normaliser", read)


def _env_chain(venv: VecEnv) -> list[object]:
    """The vec env, each wrapper of its one env from the outside in, and the simulator."""
    chain: list[object] = [venv]
    env = venv.envs[0]  # type: ignore[attr-defined]
    while True:
        chain.append(env)
        if not hasattr(env, "env"):
            break
        env = env.env
    if hasattr(env, "sim"):
        chain.append(env.sim)
    return chain


def _training_env(model: OffPolicyAlgorithm) -> VecEnv:
    env = model.get_env()
    return env.venv if isinstance(env, VecNormalize) else env


def training_state(model: OffPolicyAlgorithm) -> tuple[dict[str, Any], ArrayStore]:
    """Everything but the tensors that a resume needs, as plain JSON and arrays."""
    arrays: ArrayStore = {}
    tree = {
        "format": TRAINING_FORMAT,
        "model": object_state(model, arrays, "model", exclude=model._excluded_save_params()),
        "replay_buffer": object_state(model.replay_buffer, arrays, "replay"),
        "env": [object_state(part, arrays, f"env{i}", exclude=("env", "envs"))
                for i, part in enumerate(_env_chain(_training_env(model)))],
        "rng": encode(_rng_state(model), arrays, "rng"),
    }
    return tree, arrays


def restore_training_state(model: OffPolicyAlgorithm, tree: dict[str, Any],
                           arrays: ArrayStore) -> None:
    """Put `training_state`'s values on `model`, freshly built from the run's settings."""
    if not isinstance(tree, dict) or tree.get("format") != TRAINING_FORMAT:
        raise ValueError(f"not a training state of format {TRAINING_FORMAT}")
    restore_object(model, tree["model"], arrays)
    restore_object(model.replay_buffer, tree["replay_buffer"], arrays)
    chain = _env_chain(_training_env(model))
    if len(tree["env"]) != len(chain):
        raise ValueError(f"{len(tree['env'])} env layers saved, the run's env has {len(chain)}")
    for part, state in zip(chain, tree["env"], strict=True):
        restore_object(part, state, arrays)
    _set_rng_state(model, decode(tree["rng"], arrays))


def _save_arrays(path: Path, arrays: ArrayStore) -> None:
    """Compressed: a replay buffer is allocated whole, its unfilled rows zeros."""
    with atomic_open(path) as handle:
        np.savez_compressed(handle, **arrays)


def _load_arrays(path: Path) -> ArrayStore:
    with np.load(path, allow_pickle=False) as archive:
        return {name: archive[name] for name in archive.files}


def save(directory: Path, model: OffPolicyAlgorithm, state: dict[str, Any]) -> None:
    """Write a checkpoint of `model` at `state["step"]` and commit `state` with it.

    Must be called between `learn` calls (the env is then between two steps). Files of
    earlier checkpoints are removed once the new one is committed.
    """
    tag = _tag(int(state["step"]))
    if is_jax(model):
        with atomic_open(directory / f"{tag}.model.msgpack") as handle:
            _save_jax(handle, model)
    else:
        with atomic_open(directory / f"{tag}.model.zip") as handle:
            model.save(handle)
    env = model.get_env()
    if isinstance(env, VecNormalize):
        save_json(directory / f"{tag}.normalizer.json", normalizer_state(env))
    tree, arrays = training_state(model)
    _save_arrays(directory / f"{tag}.training.npz", arrays)
    save_json(directory / f"{tag}.training.json", tree)
    save_json(directory / STATE, {**state, "tag": tag})
    for path in directory.glob("step*"):
        if not path.name.startswith(f"{tag}."):
            path.unlink()


def _load_tensors(model: OffPolicyAlgorithm, model_zip: Path) -> None:
    """The archive's state dicts and torch variables onto `model` (torch `weights_only`; the
    archive's pickled `data` part is not read)."""
    _, params, variables = load_from_zip_file(model_zip, device="cpu", load_data=False)
    model.set_parameters(params, exact_match=True, device="cpu")
    names = set(model._get_torch_save_params()[1])
    for name, tensor in (variables or {}).items():
        if name not in names:
            raise ValueError(f"unexpected torch variable {name!r}")
        target = model
        for part in name.split("."):
            target = getattr(target, part)
        target.data.copy_(tensor.data)


def load(directory: Path, model: OffPolicyAlgorithm) -> tuple[OffPolicyAlgorithm, dict]:
    """`model` (freshly built from the run's settings, on its training env) given the
    committed checkpoint's tensors, replay buffer, env and RNG states, and that state."""
    state = read_state(directory)
    if state is None:
        raise FileNotFoundError(f"no checkpoint in {directory}")
    tag = state["tag"]
    for part in PICKLED_PARTS:
        if (directory / f"{tag}.{part}").exists():
            raise RunError(f"checkpoint {directory / f'{tag}.{part}'} is pickled, and pickles "
                           f"are never loaded (they can run code); {AFRESH}")
    if is_jax(model):
        model_file = directory / f"{tag}.model.msgpack"
        load_or_fail(model_file, "checkpoint model", lambda: _load_jax(model, model_file))
    else:
        model_file = directory / f"{tag}.model.zip"
        load_or_fail(model_file, "checkpoint model", lambda: _load_tensors(model, model_file))
    normalizer = directory / f"{tag}.normalizer.json"
    env = model.get_env()
    if isinstance(env, VecNormalize) != normalizer.exists():
        raise RunError(f"checkpoint {directory}: the run standardises observations "
                       f"{'but' if isinstance(env, VecNormalize) else 'not, yet'} has "
                       f"{'no ' if isinstance(env, VecNormalize) else ''}{normalizer.name}; "
                       f"{AFRESH}")
    if isinstance(env, VecNormalize):
        stats = read_normalizer(normalizer)
        load_or_fail(normalizer, "checkpoint normaliser",
                     lambda: restore_normalizer(env, stats))
    tree_path, arrays_path = (directory / f"{tag}.{part}" for part in TRAINING_PARTS)
    tree = load_or_fail(tree_path, "checkpoint training state", lambda: read_json(tree_path))
    arrays = load_or_fail(arrays_path, "checkpoint training arrays",
                          lambda: _load_arrays(arrays_path))
    load_or_fail(tree_path, "checkpoint training state",
                 lambda: restore_training_state(model, tree, arrays))
    return model, state


def normalizer_path(directory: Path) -> Path | None:
    """The normaliser statistics of the committed checkpoint, None for a run without."""
    state = read_state(directory)
    path = None if state is None else directory / f"{state['tag']}.normalizer.json"
    return path if path is not None and path.exists() else None


def model_path(directory: Path) -> Path | None:
    """The model file of the committed checkpoint (SB3's zip or sbx's msgpack)."""
    state = read_state(directory)
    if state is None:
        return None
    found = [directory / f"{state['tag']}.{part}" for part in MODEL_PARTS]
    return next((path for path in found if path.exists()), found[0])


def drop_training_state(directory: Path) -> None:
    """Keep only the committed model (and normaliser) of a finished run."""
    state = read_state(directory)
    if state is None:
        return
    for part in (*TRAINING_PARTS, *PICKLED_PARTS):
        (directory / f"{state['tag']}.{part}").unlink(missing_ok=True)
