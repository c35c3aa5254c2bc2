"""Execute a numbered notebook (jupytext percent source) headless for one profile.

The committed sources stay clean `.py` files; executed copies go to
results/<profile>/notebooks/<name>.ipynb so a reader sees the outputs.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

from infra.cli import InputError, OneLineParser, entry_point
from infra.paths import ROOT, repo_relative, results_dir
from pipeline.publish.notebook_inputs import INPUTS_FILE, NOTEBOOK_ENV, output_files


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
    # Kernel sockets go in a short folder of their own (a Unix socket path has ~100 bytes).
    with (tempfile.TemporaryDirectory(dir=out.parent, prefix=f".{source.stem}.") as tmp,
          tempfile.TemporaryDirectory(prefix="nbkernel-") as sockets):
        raw = Path(tmp) / f"{source.stem}.ipynb"
        jupytext.write(notebook, raw)
        executed = Path(tmp) / "executed.ipynb"
        started = time.time()
        os.environ[NOTEBOOK_ENV] = source.stem  # the kernel checks what it writes
        try:
            papermill.execute_notebook(
                str(raw), str(executed), parameters={"profile": profile}, cwd=str(ROOT),
                kernel_name="python3", progress_bar=False, request_save_on_cell_execute=False,
                kernel_manager_class=_ipc_kernel_manager(sockets),
            )
        finally:
            os.environ.pop(NOTEBOOK_ENV, None)
        unwritten = [f for f in output_files(profile, source.stem)
                     if not f.is_file() or f.stat().st_mtime < started - 1]
        if unwritten:
            raise InputError(f"{source}: did not write {repo_relative(unwritten[0])}, which "
                             f"{repo_relative(INPUTS_FILE)} says it makes")
        _strip_volatile(executed)
        executed.replace(out)
    return out


def _ipc_kernel_manager(socket_dir: str) -> type:
    """A kernel manager on Unix sockets in `socket_dir` (one folder per notebook). Over TCP,
    two notebooks started at once (make -j2) can pick the same free port and one kernel dies
    at start; IPC sockets in a shared default folder would collide the same way."""
    from jupyter_client import AsyncKernelManager
    from traitlets import default

    class IpcKernelManager(AsyncKernelManager):
        @default("transport")
        def _transport_default(self) -> str:
            return "ipc"

        @default("ip")
        def _ip_default(self) -> str:
            return str(Path(socket_dir) / "kernel")

    return IpcKernelManager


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
    parser = OneLineParser(prog="python -m pipeline.publish.notebooks")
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
