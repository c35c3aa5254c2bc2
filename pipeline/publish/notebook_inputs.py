"""The files each notebook reads, as notebooks/inputs.toml declares them, resolved for a
profile: the make rule of a notebook's output depends on them (`notebook_rules`) and the
notebook opens them through `notebook_inputs`, so what a figure is made from is declared
once, as showyourwork does for its figures.

Standard library only: pipeline.run.makefile emits the rules with the system Python.
"""

from __future__ import annotations

import os
import re
import tomllib
from functools import lru_cache
from pathlib import Path

from infra.paths import ROOT
from pipeline.grid.experiments import Grid, GridError, load_grid
from pipeline.grid.profiles import load_profile
from pipeline.grid.stages import dataset_dir, labelled_file, run_stages

INPUTS_FILE = ROOT / "notebooks" / "inputs.toml"
KINDS = ("dataset", "labels", "run")
OUTPUT = re.compile(r"(figures|tables)/[a-z0-9_]+")
EXTENSIONS = {"figures": ("png", "pdf"), "tables": ("md", "tex")}
NOTEBOOK_ENV = "PIPELINE_NOTEBOOK"  # set by pipeline.publish.notebooks while a notebook runs


def _tables(path: Path) -> dict[str, dict]:
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as error:
        raise GridError(f"{path}: cannot read the notebooks' inputs ({error})") from None
    for notebook, table in data.items():
        if not (isinstance(table, dict) and set(table) == {"reads", "makes"}
                and isinstance(table["reads"], list) and isinstance(table["makes"], list)):
            raise GridError(f"{path}: [{notebook}] must hold reads = [...] and makes = [...]")
        bad = [m for m in table["makes"] if not (isinstance(m, str) and OUTPUT.fullmatch(m))]
        if bad:
            raise GridError(f"{path}: [{notebook}] makes {bad[0]!r}: expected figures/<name> "
                            "or tables/<name>")
    return data


def outputs(path: Path = INPUTS_FILE) -> dict[str, list[str]]:
    """{notebook: [figures/<name> or tables/<name>, ...]}: what each notebook makes."""
    return {notebook: list(table["makes"]) for notebook, table in _tables(path).items()}


def output_files(profile: str, notebook: str, path: Path = INPUTS_FILE) -> list[Path]:
    """The files `notebook` declares it makes for `profile`, every extension of each."""
    out = []
    for name in outputs(path).get(notebook, []):
        folder, _, stem = name.partition("/")
        out += [ROOT / "results" / profile / folder / f"{stem}.{ext}"
                for ext in EXTENSIONS[folder]]
    return out


@lru_cache(maxsize=8)
def _outputs_of(path: Path, mtime_ns: int, notebook: str) -> tuple[str, ...]:
    """What `notebook` makes, read once per version of the declarations file."""
    return tuple(outputs(path).get(notebook, []))


def check_declared_output(folder: str, name: str, path: Path = INPUTS_FILE) -> None:
    """GridError unless the notebook running now (NOTEBOOK_ENV; none: nothing to check)
    declares `folder`/`name` among what it makes."""
    notebook = os.environ.get(NOTEBOOK_ENV)
    if notebook and f"{folder}/{name}" not in _outputs_of(path, path.stat().st_mtime_ns,
                                                          notebook):
        raise GridError(f"{path}: notebook {notebook} writes {folder}/{name}, which its "
                        "makes = [...] does not declare")


def declarations(path: Path = INPUTS_FILE) -> dict[str, list[tuple[str, str]]]:
    """{notebook: [(kind, role), ...]}; GridError naming the file and the entry otherwise."""
    out: dict[str, list[tuple[str, str]]] = {}
    for notebook, table in _tables(path).items():
        reads = table["reads"]
        pairs = []
        for item in reads:
            kind, _, role = str(item).partition(":")
            if kind not in KINDS or not role:
                raise GridError(f"{path}: [{notebook}] reads {item!r}: expected <kind>:<role> "
                                f"with kind one of {', '.join(KINDS)}")
            pairs.append((kind, role))
        out[notebook] = pairs
    return out


def resolve(grid: Grid, profile: dict, notebook: str,
            path: Path = INPUTS_FILE) -> dict[str, str]:
    """{name: file} that `notebook` reads in `profile` (paths relative to the checkout):
    `summary`, and per declaration `<role>.experts`, `<role>.unlabeled`,
    `<role>.experts_sidecar`, `<role>.unlabeled_sidecar` (dataset), `<role>.labels`,
    `<role>.label_stats` (labels) or `<role>.run` (a folder)."""
    table = declarations(path)
    if notebook not in table:
        raise GridError(f"{path}: no entry for notebook {notebook!r}")
    p = profile["name"]
    files = {"summary": f"results/{p}/summary.json"}
    for kind, role in table[notebook]:
        try:
            g = grid.role(role)
        except KeyError as error:
            raise GridError(f"{path}: [{notebook}] {error.args[0]}") from None
        if kind == "dataset":
            d, keep = dataset_dir(profile, str(g.dataset)), f"results/{p}/datasets/{g.dataset}"
            files |= {f"{role}.experts": f"{d}/experts.npz",
                      f"{role}.unlabeled": f"{d}/unlabeled.npz",
                      f"{role}.experts_sidecar": f"{keep}/experts.json",
                      f"{role}.unlabeled_sidecar": f"{keep}/unlabeled.json"}
        elif kind == "labels":
            files |= {f"{role}.labels": labelled_file(grid, profile, str(g.dataset),
                                                      str(g.labeller)),
                      f"{role}.label_stats": f"results/{p}/labels/{g.dataset}/{g.labeller}.json"}
        else:
            files[f"{role}.run"] = f"results/{p}/{g.run_dir}"
    return files


def notebook_rules(grid: Grid, profile: dict, path: Path = INPUTS_FILE) -> list[str]:
    """Make rules (prerequisites only; the Makefile's pattern rule runs the notebook) naming
    what each notebook reads: its files, and for a run folder the group's run stages. A
    notebook whose roles the profile does not run gets none (it is not made there)."""
    runs = {g.name for g in grid.for_profile(profile).groups}
    lines = []
    for notebook, reads in declarations(path).items():
        if any(grid.role(role).name not in runs for _, role in reads):
            continue
        needed = []
        for name, file in resolve(grid, profile, notebook, path).items():
            if name.endswith(".run"):
                g = grid.role(name.removesuffix(".run"))
                needed += [s.targets[0] for s in run_stages(grid, profile, g)]
            elif name != "summary":  # the pattern rule names the summary
                needed.append(file)
        if needed:
            lines += [f"results/{profile['name']}/notebooks/{notebook}.ipynb: "
                      f"{' '.join(dict.fromkeys(needed))}", ""]
    return lines


def notebook_inputs(profile: str, notebook: str) -> dict[str, Path]:
    """The files `notebook` declared, for `profile`, as absolute paths (for notebooks)."""
    files = resolve(load_grid(), load_profile(profile), notebook)
    return {name: ROOT / file for name, file in files.items()}
