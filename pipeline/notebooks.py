"""Execute a numbered notebook (jupytext percent source) headless for one profile.

The committed sources stay clean `.py` files; executed copies go to
results/<profile>/notebooks/<name>.ipynb so a reader sees the outputs.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from infra.cli import InputError, OneLineParser, entry_point
from infra.paths import ROOT, results_dir


def execute(source: Path, profile: str) -> Path:
    """Run `source` with papermill (parameter `profile`) and return the executed notebook."""
    import jupytext
    import papermill

    notebook = jupytext.read(source)
    notebook.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3",
                                       "language": "python"}
    out = results_dir(profile) / "notebooks" / f"{source.stem}.ipynb"
    out.parent.mkdir(parents=True, exist_ok=True)
    # The scratch folder sits beside the output, so the final rename never crosses filesystems.
    with tempfile.TemporaryDirectory(dir=out.parent, prefix=f".{source.stem}.") as tmp:
        raw = Path(tmp) / f"{source.stem}.ipynb"
        jupytext.write(notebook, raw)
        executed = Path(tmp) / "executed.ipynb"
        papermill.execute_notebook(
            str(raw), str(executed), parameters={"profile": profile}, cwd=str(ROOT),
            kernel_name="python3", progress_bar=False, request_save_on_cell_execute=False,
        )
        _strip_volatile(executed)
        executed.replace(out)
    return out


def _strip_volatile(path: Path) -> None:
    """Drop execution timestamps and number the cells (jupytext gives them random ids) so
    re-running gives the same file."""
    import nbformat

    nb = nbformat.read(path, as_version=4)
    nb.metadata.pop("papermill", None)
    for index, cell in enumerate(nb.cells):
        cell.metadata.pop("papermill", None)
        cell.metadata.pop("execution", None)
        cell.id = f"cell-{index:03d}"
    nbformat.write(nb, path)


@entry_point
def main(argv: list[str] | None) -> int:
    parser = OneLineParser(prog="python -m pipeline.notebooks")
    parser.add_argument("notebook", type=Path)
    parser.add_argument("--profile", required=True)
    args = parser.parse_args(argv)
    if not args.notebook.is_file():
        raise InputError(f"no notebook {args.notebook}")
    if not (results_dir(args.profile) / "summary.json").is_file():
        raise InputError(f"{results_dir(args.profile) / 'summary.json'} does not exist "
                         "(run the pipeline first)")
    print(execute(args.notebook, args.profile))
    return 0



if __name__ == "__main__":
    sys.exit(main())
