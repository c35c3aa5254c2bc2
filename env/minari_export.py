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

from contract.dataset import episode_slices, load
from env import ENV_ID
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


def family_dir(root: Path, name: str) -> Path:
    """ROOT/namespace/name: the folder holding every part (and version) of one dataset."""
    namespace, dataset, _ = parse_name(name)
    return root / namespace / dataset


def clean_leftovers(family: Path) -> None:
    """Undo what an export killed midway left beside `family`: its build folders go, and a
    previous complete set moved aside (`.<name>.old`) is put back if nothing replaced it,
    otherwise removed."""
    old = family.with_name(f".{family.name}.old")
    for build in family.parent.glob(f".{family.name}.build-*"):
        shutil.rmtree(build, ignore_errors=True)
    if old.exists():
        if family.exists():
            shutil.rmtree(old)
        else:
            os.replace(old, family)


def place_as_set(built: Path, family: Path, ours: Sequence[str]) -> None:
    """Put the folder `built` (holding the parts `ours`) in the place of `family`, keeping
    the other parts `family` holds. Two renames: the previous set is moved aside whole
    before the new one takes its place, so a reader finds either one complete set or none
    (never one new part beside an old one), and a later export restores or drops what a kill
    left (`clean_leftovers`)."""
    if family.exists():
        for entry in family.iterdir():
            if entry.name not in ours and not (built / entry.name).exists():
                shutil.copytree(entry, built / entry.name)
        old = family.with_name(f".{family.name}.old")
        os.replace(family, old)
        os.replace(built, family)
        shutil.rmtree(old)
    else:
        os.replace(built, family)


def export(data_dir: str | Path, name: str, root: str | Path) -> dict[str, Path]:
    """Write both parts of the dataset in `data_dir` as Minari datasets under `root`, as one
    set: both are built in a scratch folder beside their place, then moved in together
    (`place_as_set`); leftovers of an export killed earlier are cleaned first."""
    import gymnasium as gym
    import minari

    namespace, _, version = parse_name(name)
    data_dir, root = Path(data_dir), Path(root).resolve()  # minari joins relative paths
    files = {"expert": data_dir / "experts.npz", "unlabeled": data_dir / "unlabeled.npz"}
    loaded = {}
    for part, path in files.items():  # every input checked before any work
        sidecar = read_json(sidecar_of(path))
        if "task" not in sidecar:
            raise InputError(f"{sidecar_of(path)} records no task")
        task_from_dict(sidecar["task"], f"{sidecar_of(path)}: task")
        loaded[part] = (sidecar, load(path, require=("env_rewards", "episode_seeds"), name=part))
    family = family_dir(root, name)
    family.parent.mkdir(parents=True, exist_ok=True)
    clean_leftovers(family)
    scratch = Path(tempfile.mkdtemp(dir=family.parent, prefix=f".{family.name}.build-"))
    previous = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(scratch)
    try:
        for part, (sidecar, arrays) in loaded.items():
            task = sidecar["task"]
            spec = gym.spec(ENV_ID)
            spec = gym.envs.registration.EnvSpec(
                id=spec.id, entry_point=spec.entry_point, max_episode_steps=task["max_steps"],
                kwargs={"task": task})
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", message=".*author_email.*")
                minari.create_dataset_from_buffers(
                    dataset_id=minari_id(name, part), buffer=episode_buffers(arrays),
                    env=spec, eval_env=spec,
                    algorithm_name=str(sidecar.get("mixture_name", sidecar.get("kind"))),
                    author="otr-surgical-repro", code_permalink="experiments.toml",
                    description=f"{part} part of dataset {name} ({data_dir}); seed "
                                f"{sidecar.get('seed')}", data_format="hdf5")
        place_as_set(scratch / namespace / family.name, family,
                     [f"{part}-v{version}" for part in files])
    finally:
        if previous is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = previous
        shutil.rmtree(scratch, ignore_errors=True)
    return {part: root / minari_id(name, part) for part in files}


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
