"""Shared by the output-set tests: two sets of files, writing one, reading a directory."""

from __future__ import annotations

from slenderflight.output import MANIFEST, OutputSet

OLD = {
    "trajectory.nc": b"old nc",
    "summary.json": b"old json",
    "trajectory.png": b"old png",
    "joint_angle.png": b"old png 2",
}
NEW = {"trajectory.nc": b"new nc" * 1000, "summary.json": b"new json"}


def write_set(directory, files: dict[str, bytes], command: str = "run", **meta) -> list:
    """Write ``files`` as the ``command`` set of ``directory`` and commit it."""
    with OutputSet(directory, command) as out:
        for name, data in files.items():
            out.write_bytes(name, data)
        return out.commit(**meta)


def contents(directory) -> dict[str, bytes]:
    """The regular, visible files of ``directory`` but the manifest, by name."""
    return {
        p.name: p.read_bytes()
        for p in directory.iterdir()
        if p.is_file() and not p.is_symlink() and p.name != MANIFEST and p.name[0] != "."
    }
