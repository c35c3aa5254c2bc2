"""Notebook kernels talk over Unix sockets in a folder per notebook, so two notebooks started at
once (make -j2) cannot collide on a TCP port or on shared socket names."""

from pathlib import Path

from pipeline.publish.notebooks import _ipc_kernel_manager


def test_kernels_use_ipc_sockets_in_their_own_folder(tmp_path: Path) -> None:
    first = _ipc_kernel_manager(str(tmp_path / "a"))(kernel_name="python3")
    second = _ipc_kernel_manager(str(tmp_path / "b"))(kernel_name="python3")
    assert first.transport == second.transport == "ipc"
    assert Path(first.ip).parent == tmp_path / "a"
    assert Path(second.ip).parent == tmp_path / "b"
    assert first.ip != second.ip
