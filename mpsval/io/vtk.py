"""ParaView export: one VTK XML PolyData file (.vtp) per completed snapshot and a .pvd index.

Every particle is a vertex at its position in metres. A 2-D run lies in VTK's x-z plane, y = 0,
so that z is up in ParaView as in the archive (view it along -Y). Point arrays: ``p`` (Pa),
``velocity`` (m/s, (u, 0, w) in 2-D), ``n`` (number density), ``free_surface`` (1 on the free
surface), ``kind`` (the archive's codes: 0 fluid, 1 wall, 2 dummy) and ``id`` (the archive's
particle id: particles are never reordered or removed, a deactivated one stays frozen where it
left, so the id of a particle is the same in every snapshot and survives ParaView's filters).
The field-data string array ``kind_names`` names the kinds: its k-th value is the name of kind
code k, taken from the archive's ``flag_meanings``.

Numeric arrays are written inline as base64 binary (a UInt32 byte count, then the little-endian
data), which every VTK XML reader accepts; ``kind_names`` as VTK's ASCII string array (the bytes
of each name, each name ended by a 0).
"""

from __future__ import annotations

import base64
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from mpsval.io import run_archive as ra

#: VTK's components of the archive's positions and velocities: a 2-D run's (x, z) is VTK's (x, 0, z)
VTK_AXES, VTK_VELOCITIES = ("x", "y", "z"), ("u", "v", "w")
VTK_TYPES = {np.dtype("float32"): "Float32", np.dtype("float64"): "Float64", np.dtype("int32"): "Int32",
             np.dtype("int64"): "Int64", np.dtype("int8"): "Int8", np.dtype("uint8"): "UInt8"}


def _data_array(name: str, values: np.ndarray, components: int = 1) -> str:
    values = np.ascontiguousarray(values).astype(values.dtype.newbyteorder("<"), copy=False)
    raw = values.tobytes()
    payload = base64.b64encode(np.uint32(len(raw)).tobytes() + raw).decode("ascii")
    return (f'<DataArray type="{VTK_TYPES[values.dtype.newbyteorder("=")]}" Name={quoteattr(name)} '
            f'NumberOfComponents="{components}" format="binary">{payload}</DataArray>')


def _string_array(name: str, values: list[str]) -> str:
    codes = " ".join(" ".join(str(byte) for byte in value.encode("ascii") + b"\0") for value in values)
    return f'<Array type="String" Name={quoteattr(name)} NumberOfTuples="{len(values)}" format="ascii">{codes}</Array>'


def write_vtp(path: Path, points: np.ndarray, point_data: dict[str, tuple[np.ndarray, int]],
              field_strings: dict[str, list[str]]) -> None:
    n = len(points)
    connectivity = np.arange(n, dtype=np.int64)
    offsets = np.arange(1, n + 1, dtype=np.int64)
    arrays = "".join(_data_array(name, values, components) for name, (values, components) in point_data.items())
    strings = "".join(_string_array(name, values) for name, values in field_strings.items())
    xml = ('<?xml version="1.0"?>\n<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" '
           'header_type="UInt32">\n<PolyData>\n'
           f'<FieldData>{strings}</FieldData>\n'
           f'<Piece NumberOfPoints="{n}" NumberOfVerts="{n}" NumberOfLines="0" NumberOfStrips="0" NumberOfPolys="0">\n'
           f'<PointData Scalars="p" Vectors="velocity">{arrays}</PointData>\n'
           f'<Points>{_data_array("Points", points, 3)}</Points>\n'
           f'<Verts>{_data_array("connectivity", connectivity)}{_data_array("offsets", offsets)}</Verts>\n'
           '</Piece>\n</PolyData>\n</VTKFile>\n')
    path.write_text(xml)


def _flag_names(flags) -> list[str]:
    """The flag meanings of a CF flag variable, the k-th for the value k (the kinds are 0, 1, 2)."""
    values = [int(v) for v in np.asarray(flags.attrs["flag_values"])]
    meanings = str(flags.attrs["flag_meanings"]).split()
    names = [""] * (max(values) + 1)
    for value, meaning in zip(values, meanings, strict=True):
        names[value] = meaning
    return names


def export(run_dir: Path, every: int = 1, out: Path | None = None) -> Path:
    """Writes out/snapshot_NNNNNN.vtp for every ``every``-th completed snapshot and out/run.pvd."""
    run_dir = ra.require_run(run_dir)
    with ra.open_particles(run_dir) as ds:
        if not ds.sizes["time"]:
            raise ra.ArchiveError(f"{run_dir} holds no complete snapshot yet; nothing to export")
        out = ra.output_directory(out if out is not None else run_dir / "vtk")
        names = [c for c in VTK_AXES if c in ds]
        velocities = [c for c in VTK_VELOCITIES if c in ds]
        kind = ds["kind"].values.astype(np.int32)
        ident = ds["particle"].values.astype(np.int64)
        kind_names = _flag_names(ds["kind"])
        entries = []
        for k in range(0, ds.sizes["time"], every):
            snap = ds.isel(time=k)
            n = ds.sizes["particle"]
            points = np.zeros((n, 3), dtype=np.float32)
            velocity = np.zeros((n, 3), dtype=np.float32)
            for name in names:
                points[:, VTK_AXES.index(name)] = snap[name].values
            for name in velocities:
                velocity[:, VTK_VELOCITIES.index(name)] = snap[name].values
            filename = f"snapshot_{k:06d}.vtp"
            write_vtp(out / filename, points, {
                "p": (snap["p"].values.astype(np.float32), 1),
                "velocity": (velocity, 3),
                "n": (snap["n"].values.astype(np.float32), 1),
                "kind": (kind, 1),
                "free_surface": (snap["free_surface"].values.astype(np.int32), 1),
                "id": (ident, 1),
            }, {"kind_names": kind_names})
            entries.append(f'<DataSet timestep="{float(snap["time"]):.9g}" part="0" file="{filename}"/>')
    index = out / "run.pvd"
    index.write_text('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
                     "<Collection>\n" + "\n".join(entries) + "\n</Collection>\n</VTKFile>\n")
    return index
