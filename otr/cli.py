"""Command line: `python -m otr label --experts E.npz --dataset D.npz --out L.npz`.

Writes L.npz (the dataset with OTR `rewards` and per-episode `expert_index`,
`episode_index`, `expert_scores`) and its sidecar L.json as one file set. Every numeric
option is range-checked before any work. Each Sinkhorn solve's L1 column-marginal error is
recorded in the sidecar (`marginal_error`); above 1e-4 (otr.config.MARGINAL_ERROR_WARN) a
warning goes to stderr, above 1e-2 (MARGINAL_ERROR_FAIL) nothing is written and the exit
status is 1. The defaults give at most 2e-6 on the collected data.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from contract.dataset import episode_totals
from contract.labels import correlation, label_diagnostics
from infra.cli import (
    OneLineParser,
    add_dataclass_options,
    bounded_float,
    dataclass_from_args,
    entry_point,
)
from infra.fileset import INPUTS_KEY, check_output_file, input_hashes, sidecar_of
from infra.jsonl import read_json
from otr import io
from otr.config import MARGINAL_ERROR_FAIL, MARGINAL_ERROR_WARN, OTRConfig
from otr.labelling import default_chunk_size, default_workers, label_dataset, memory_bound_bytes
from otr.validation import InputError

ADDED_KEYS = ("rewards", "expert_index", "episode_index", "expert_scores")


PRESET_FIELDS = ("alpha", "beta", "normalize_beta_by_dim")  # set by --preset unless given


def _preset_option(name: str) -> dict[str, Any]:
    """argparse keywords of a preset field: its type and help from OTRConfig, default None
    (meaning: the preset's value)."""
    f = next(f for f in dataclasses.fields(OTRConfig) if f.name == name)
    meta, option = f.metadata, "--" + name.replace("_", "-")
    if meta["kind"] is bool:
        return {"action": argparse.BooleanOptionalAction, "default": None,
                "help": f"{meta['help']} (default: the preset's)"}
    parse = bounded_float(meta["low"], meta["high"], option, open_low=meta["open_low"])
    return {"type": parse, "default": None,
            "help": f"{meta['help']} (in {'(' if meta['open_low'] else '['}{meta['low']:g}, "
                    f"{meta['high']:g}]; default: the preset's)"}


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="python -m otr", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    p = sub.add_parser("label", help="label a dataset with OTR rewards")
    p.add_argument("--experts", required=True, help="expert demonstrations (.npz)")
    p.add_argument("--dataset", required=True, help="unlabeled dataset (.npz)")
    p.add_argument("--out", required=True, help="labelled output (.npz); sidecar: .json")
    p.add_argument("--preset", choices=("paper", "locomotion"), default="paper",
                   help="paper: alpha=5, beta=1; locomotion: alpha=5, beta=5/obs_dim")
    for name in PRESET_FIELDS:
        p.add_argument("--" + name.replace("_", "-"), dest=name, **_preset_option(name))
    add_dataclass_options(p, OTRConfig, exclude=PRESET_FIELDS)
    p.add_argument("--features", type=_feature_list, default=None,
                   help="comma-separated observation names the atoms keep (names from the "
                        "datasets' JSON sidecars; default: every entry)")
    return parser


def _feature_list(text: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in text.split(","))
    if not all(names) or len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"expected distinct comma-separated names, got {text!r}")
    return names


def feature_columns(features: Sequence[str], *datasets: str) -> list[int]:
    """Columns of `features` in the observations of every dataset, from the
    `observation_names` of their sidecars; InputError if a sidecar lacks them or they differ."""
    names = None
    for path in datasets:
        sidecar = sidecar_of(Path(path))
        if not sidecar.is_file():
            raise InputError(f"--features needs observation names: {sidecar} does not exist")
        found = read_json(sidecar).get("observation_names")
        if not isinstance(found, list):
            raise InputError(f"--features needs observation names: {sidecar} has none")
        if names is not None and found != names:
            raise InputError(f"observation names differ between {datasets[0]} and {path}")
        names = found
    unknown = [f for f in features if f not in names]  # type: ignore[operator]
    if unknown:
        raise InputError(f"--features: unknown observation names {unknown}; known: "
                         f"{', '.join(names)}")  # type: ignore[arg-type]
    return [names.index(f) for f in features]  # type: ignore[union-attr]


def config_from_args(args: argparse.Namespace) -> OTRConfig:
    base = OTRConfig.locomotion() if args.preset == "locomotion" else OTRConfig()
    given = {k: getattr(args, k) for k in PRESET_FIELDS if getattr(args, k) is not None}
    preset = {k: getattr(base, k) for k in PRESET_FIELDS}
    return dataclass_from_args(OTRConfig, args, **{**preset, **given})


def convergence(errors: np.ndarray) -> dict[str, Any]:
    """Summary of the per-pair marginal errors against the documented bounds."""
    return {
        "max": float(errors.max()),
        "median": float(np.median(errors)),
        "pairs": int(errors.size),
        "pairs_above_warn": int(np.count_nonzero(errors > MARGINAL_ERROR_WARN)),
        "warn_above": MARGINAL_ERROR_WARN,
        "fail_above": MARGINAL_ERROR_FAIL,
    }


def check_paths(args: argparse.Namespace) -> Path:
    """The resolved output path, once it is known to be writable and not an input."""
    return check_output_file(args.out, [args.experts, args.dataset])


def _correlation(x: np.ndarray, y: np.ndarray) -> dict[str, float | int | None]:
    return {**correlation(x, y), "n": int(x.size)}


def label(args: argparse.Namespace) -> dict[str, Any]:
    """Run the `label` command; returns the sidecar."""
    config = config_from_args(args)
    check_paths(args)
    t0 = time.perf_counter()
    experts = io.load_npz(args.experts, "experts", config.use_actions)
    dataset = io.load_npz(args.dataset, "dataset", config.use_actions, unchecked=ADDED_KEYS)
    inputs = input_hashes([args.experts, args.dataset])  # the files just read
    e_obs, e_ids, e_act = io.dataset_arrays(experts, config.use_actions)
    d_obs, d_ids, d_act = io.dataset_arrays(dataset, config.use_actions)
    if e_obs.shape[1] != d_obs.shape[1]:
        raise InputError(f"observation dimension differs: experts have {e_obs.shape[1]}, "
                         f"dataset has {d_obs.shape[1]}")
    columns = None
    if args.features is not None:
        columns = feature_columns(args.features, args.experts, args.dataset)
        e_obs, d_obs = e_obs[:, columns], d_obs[:, columns]
    if config.use_actions and e_act.shape[1] != d_act.shape[1]:
        raise InputError(f"action dimension differs: experts have {e_act.shape[1]}, "
                         f"dataset has {d_act.shape[1]}")
    t1 = time.perf_counter()
    labels = label_dataset(d_obs, d_ids, e_obs, e_ids, config, d_act, e_act)
    t2 = time.perf_counter()
    solves = convergence(labels.details.marginal_error)
    if not solves["max"] <= MARGINAL_ERROR_FAIL:  # NaN fails too
        raise InputError(f"Sinkhorn did not converge: marginal error {solves['max']:.3g} > "
                         f"{MARGINAL_ERROR_FAIL:g} (raise --iterations or --epsilon); "
                         "nothing written")
    if solves["max"] > MARGINAL_ERROR_WARN:
        print(f"warning: Sinkhorn marginal error {solves['max']:.3g} > {MARGINAL_ERROR_WARN:g} "
              f"in {solves['pairs_above_warn']} of {solves['pairs']} solves; the labels are "
              "approximate", file=sys.stderr)

    out_arrays = dict(dataset)
    out_arrays["rewards"] = labels.rewards
    out_arrays["expert_index"] = labels.expert_index
    out_arrays["episode_index"] = labels.episode_index
    out_arrays["expert_scores"] = labels.scores.astype(np.float32)
    lengths = [len(r) for r in labels.details.rewards]
    expert_lengths = np.unique(e_ids, return_counts=True)[1]
    n_experts = int(labels.scores.shape[1])
    sidecar: dict[str, Any] = {
        "command": "label",
        "experts": str(args.experts),
        "dataset": str(args.dataset),
        INPUTS_KEY: inputs,
        "out": str(args.out),
        "config": config.to_dict(),
        "effective_beta": config.effective_beta(
            d_obs.shape[1] + (d_act.shape[1] if config.use_actions else 0)
        ),
        "chunk_size": default_chunk_size(config),
        "workers": default_workers(config),
        "memory_bound_bytes": memory_bound_bytes(max(lengths), int(expert_lengths.max()), config),
        "n_transitions": int(d_obs.shape[0]),
        "n_episodes": len(lengths),
        "episode_length": {"min": min(lengths), "max": max(lengths)},
        "n_experts": n_experts,
        "expert_wins": np.bincount(labels.expert_index, minlength=n_experts).tolist(),
        "rewards": {
            "min": float(labels.rewards.min()),
            "max": float(labels.rewards.max()),
            "mean": float(labels.rewards.mean()),
        },
        # cosine cost of a zero-norm state is 1 against every state (reward alpha e^-beta)
        "zero_norm_states": {
            "dataset": int(np.count_nonzero(~np.any(d_obs != 0, axis=1))),
            "experts": int(np.count_nonzero(~np.any(e_obs != 0, axis=1))),
        },
        "max_marginal_error": solves["max"],
        "marginal_error": solves,
        "kernel_rebuilds": int(labels.details.n_absorptions.sum()),
        "replaced_keys": sorted(k for k in ADDED_KEYS if k in dataset),
        "timing_s": {"load": t1 - t0, "label": t2 - t1},
    }
    if args.features is not None:
        sidecar["features"] = list(args.features)
    sidecar["correlation"] = None
    if "env_rewards" in dataset:  # finite and one per transition (contract.dataset)
        env = np.asarray(dataset["env_rewards"], np.float64)
        otr_ret = episode_totals(labels.rewards, dataset["episode_ids"])
        env_ret = episode_totals(env, dataset["episode_ids"])
        sidecar["correlation"] = {
            "per_step": _correlation(labels.rewards.astype(np.float64), env),
            "per_episode_return": _correlation(otr_ret, env_ret),
        }
        sidecar["diagnostics"] = label_diagnostics(labels.rewards, env, dataset["episode_ids"])
    t3 = time.perf_counter()
    sidecar["timing_s"]["total_before_write"] = t3 - t0
    io.write_outputs(args.out, out_arrays, sidecar)
    return sidecar



@entry_point
def main(argv: Sequence[str] | None) -> int:
    args = build_parser().parse_args(argv)
    if args.command == "label":
        sidecar = label(args)
        print(f"wrote {args.out} and {sidecar_of(args.out)} "
              f"({sidecar['n_episodes']} episodes, "
              f"{sidecar['timing_s']['label']:.2f} s labelling)")
    return 0
