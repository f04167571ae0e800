"""Meshes in a format MuJoCo reads: binary STL copies of Collada, OBJ and ASCII STL files.

MuJoCo's mesh decoder reads binary STL (and OBJ and MSH) only; example-robot-data ships
Collada (``.dae``) and OBJ meshes for some arms, and ASCII STL is common in hand-written
robot packages. The collision check and the viewer read all of them through trimesh
(:func:`optdesign.collision.meshes.load_mesh`), so the MJCF export reads them the same way
and writes one binary STL per mesh that is not a binary STL already: the MJCF scene then
holds the very triangles the collision check used. OBJ files are converted too — MuJoCo's
OBJ reader rejects files with several objects or non-triangle faces that trimesh merges.
"""

from __future__ import annotations

from pathlib import Path

from optdesign.collision.meshes import load_mesh

#: Size of the header and of the triangle count of a binary STL file [bytes].
_STL_HEADER = 80 + 4

#: Bytes per triangle of a binary STL file (normal, three vertices, attribute).
_STL_TRIANGLE = 50


def is_binary_stl(path: str | Path) -> bool:
    """Whether ``path`` is a binary STL file (its size is that of its triangle count).

    An ASCII STL file starts with ``solid`` like some binary ones do, so the size test
    decides: a binary file is exactly 84 + 50·n bytes for the n triangles its header counts.
    """
    path = Path(path)
    if path.suffix.lower() != ".stl" or not path.is_file():
        return False
    size = path.stat().st_size
    if size < _STL_HEADER:
        return False
    with path.open("rb") as f:
        f.seek(80)
        count = int.from_bytes(f.read(4), "little")
    return size == _STL_HEADER + _STL_TRIANGLE * count


def mujoco_mesh_name(path: str | Path) -> str:
    """File name under which MuJoCo reads the mesh ``path``.

    The file's own name for a binary STL; otherwise ``<stem>_<format>.stl`` (the format in
    the name keeps ``arm.dae`` and ``arm.stl`` of one package apart).
    """
    path = Path(path)
    if is_binary_stl(path):
        return path.name
    return f"{path.stem}_{path.suffix.lstrip('.').lower() or 'mesh'}.stl"


def write_mujoco_mesh(source: str | Path, folder: str | Path, link: str | None = None) -> str:
    """Write ``source`` into ``folder`` as MuJoCo reads it; return the file name written.

    Args:
        source: The mesh file (any format trimesh reads: STL, Collada, OBJ, …).
        folder: Destination folder (exists).
        link: Link the mesh belongs to, for the error message.

    Raises:
        MeshError: The file is missing, unreadable or holds no triangles.
    """
    name = mujoco_mesh_name(source)
    target = Path(folder) / name
    if name == Path(source).name:
        if Path(source).resolve() != target.resolve():
            target.write_bytes(Path(source).read_bytes())
        return name
    load_mesh(source, link).export(str(target), file_type="stl")
    return name
