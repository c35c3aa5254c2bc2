"""Export a dataset (`env collect` / `baselines replay` output) as Minari datasets.

`python -m env.minari_export --data DIR --name activetrack/square-medium-v1 --out ROOT` writes
two Minari datasets under ROOT: `activetrack/square-medium/expert-v1` (the demonstrations) and
`activetrack/square-medium/unlabeled-v1` (the unlabeled trajectories with their true rewards).
Each carries the environment spec of the task it was collected on, so
`minari.load_dataset(id).recover_environment()` returns that task. The `.npz` files stay the
pipeline's own format; this is a copy for other tools.
"""

from __future__ import annotations

import os
import re
import shutil
import sys
import tempfile
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from env import ENV_ID
from env.dataset import episode_slices, load
from env.task_io import task_from_dict
from infra.cli import InputError, OneLineParser, UsageError, entry_point
from infra.fileset import sidecar_of
from infra.jsonl import read_json

PARTS = ("expert", "unlabeled")
NAME = re.compile(r"([a-z0-9][a-z0-9_]*)/([a-z0-9][a-z0-9_-]*)-v(\d+)")


def parse_name(name: str) -> tuple[str, str, int]:
    """(namespace, dataset name, version) of `namespace/name-vN`; UsageError otherwise."""
    match = NAME.fullmatch(name)
    if match is None:
        raise UsageError(f"--name must look like namespace/name-v1 (lower case), got {name!r}")
    return match.group(1), match.group(2), int(match.group(3))


def minari_id(name: str, part: str) -> str:
    """The Minari id of one part: namespace/name/part-vN."""
    namespace, dataset, version = parse_name(name)
    return f"{namespace}/{dataset}/{part}-v{version}"


def episode_buffers(arrays: dict[str, np.ndarray]) -> list:
    """One minari EpisodeBuffer per episode: T + 1 observations, T actions and true rewards."""
    from minari.data_collector import EpisodeBuffer

    seeds = arrays["episode_seeds"]
    out = []
    for i, s in enumerate(episode_slices(arrays["episode_ids"])):
        obs = np.concatenate([arrays["observations"][s], arrays["next_observations"][s][-1:]])
        out.append(EpisodeBuffer(
            id=i, seed=int(seeds[i]), observations=obs.astype(np.float32),
            actions=arrays["actions"][s].astype(np.float32),
            rewards=arrays["env_rewards"][s].astype(np.float64).tolist(),
            terminations=arrays["terminals"][s].tolist(),
            truncations=arrays["timeouts"][s].tolist(), infos={}))
    return out


def export(data_dir: str | Path, name: str, root: str | Path) -> dict[str, Path]:
    """Write both parts of the dataset in `data_dir` as Minari datasets under `root` (each
    replaced as a whole: built in a temporary folder beside it, then moved into place)."""
    import gymnasium as gym
    import minari

    parse_name(name)
    data_dir, root = Path(data_dir), Path(root).resolve()  # minari joins relative paths
    files = {"expert": data_dir / "experts.npz", "unlabeled": data_dir / "unlabeled.npz"}
    out: dict[str, Path] = {}
    for part, path in files.items():
        sidecar = read_json(sidecar_of(path))
        if "task" not in sidecar:
            raise InputError(f"{sidecar_of(path)} records no task")
        task = sidecar["task"]
        task_from_dict(task, f"{sidecar_of(path)}: task")  # checked before any work
        arrays = load(path, require=("env_rewards", "episode_seeds"), name=part)
        spec = gym.spec(ENV_ID)
        spec = gym.envs.registration.EnvSpec(
            id=spec.id, entry_point=spec.entry_point, max_episode_steps=task["max_steps"],
            kwargs={"task": task})
        dataset_id = minari_id(name, part)
        target = root / dataset_id
        target.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=target.parent, prefix=f".{target.name}.") as scratch:
            previous = os.environ.get("MINARI_DATASETS_PATH")
            os.environ["MINARI_DATASETS_PATH"] = scratch
            try:
                with warnings.catch_warnings():
                    warnings.filterwarnings("ignore", message=".*author_email.*")
                    minari.create_dataset_from_buffers(
                        dataset_id=dataset_id, buffer=episode_buffers(arrays), env=spec,
                        eval_env=spec,
                        algorithm_name=str(sidecar.get("mixture_name", sidecar.get("kind"))),
                        author="otr-surgical-repro", code_permalink="experiments.toml",
                        description=f"{part} part of dataset {name} ({data_dir}); seed "
                                    f"{sidecar.get('seed')}", data_format="hdf5")
            finally:
                if previous is None:
                    os.environ.pop("MINARI_DATASETS_PATH", None)
                else:
                    os.environ["MINARI_DATASETS_PATH"] = previous
            if target.exists():
                shutil.rmtree(target)
            os.replace(Path(scratch) / dataset_id, target)
        out[part] = target
    return out


@entry_point
def main(argv: Sequence[str] | None) -> int:
    parser = OneLineParser(prog="python -m env.minari_export", description=__doc__)
    parser.add_argument("--data", type=Path, required=True,
                        help="dataset folder (experts.npz, unlabeled.npz and sidecars)")
    parser.add_argument("--name", required=True, help="namespace/name-vN")
    parser.add_argument("--out", type=Path, required=True, help="Minari datasets root")
    args = parser.parse_args(argv)
    parse_name(args.name)
    if not args.data.is_dir():
        raise InputError(f"--data {args.data} is not a folder")
    if args.out.exists() and not args.out.is_dir():
        raise InputError(f"--out {args.out} exists and is not a folder")
    for part, path in export(args.data, args.name, args.out).items():
        print(f"{part}: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
