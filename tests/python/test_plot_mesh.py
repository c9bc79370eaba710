"""scripts/plot_mesh.py on fixture snapshots written here with meshio: two unit
hexahedra side by side and one line cell, with the arrays of the solver's mesh files
(docs/armsim.md, "Mesh files"). The boundary faces, the PNG, the choice of a
snapshot from a .pvd, and the one-line errors."""
import subprocess
import sys

import matplotlib.image
import meshio
import numpy as np
import pytest

import plot_mesh
from helpers import ROOT

SCRIPT = ROOT / "scripts" / "plot_mesh.py"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

# Two unit cubes sharing the face x = 1, VTK_HEXAHEDRON node order (0–3 at z = 0,
# 4–7 above them), and two points of their own for the line (a muscle path).
POINTS = np.array(
    [[x, y, z] for z in (0.0, 1.0) for y in (0.0, 1.0) for x in (0.0, 1.0, 2.0)]
    + [[0.0, 0.5, 1.5], [2.0, 0.5, 1.5]])


def node(x, y, z):
    return 6 * z + 3 * y + x


HEXES = np.array([
    [node(x, 0, 0), node(x + 1, 0, 0), node(x + 1, 1, 0), node(x, 1, 0),
     node(x, 0, 1), node(x + 1, 0, 1), node(x + 1, 1, 1), node(x, 1, 1)]
    for x in (0, 1)])
LINES = np.array([[12, 13]])


def write_snapshot(path, scale=1.0):
    nan = np.array([np.nan])
    displacement = np.zeros_like(POINTS)
    displacement[:, 2] = 1e-3 * scale * POINTS[:, 0]
    mesh = meshio.Mesh(
        POINTS + displacement,
        [("hexahedron", HEXES), ("line", LINES)],
        point_data={"displacement": displacement, "velocity": np.zeros_like(POINTS)},
        cell_data={
            "von_mises": [np.array([100.0, 300.0]) * scale, nan],
            "strain_energy_density": [np.array([1.0, 2.0]) * scale, nan],
            "volume_ratio": [np.array([0.999, 1.001]), nan],
            "axial_force": [np.array([np.nan, np.nan]), np.array([12.5])],
            "part": [np.array([0, 0], dtype=np.int32), np.array([-1], dtype=np.int32)],
            "element": [np.array([12, 13], dtype=np.int32), np.array([0], dtype=np.int32)],
        },
    )
    meshio.write(path, mesh, file_format="vtu", binary=True, compression=None)
    return path


def write_pvd(path, entries):
    rows = "".join(f'    <DataSet timestep="{t}" group="" part="0" file="{name}"/>\n'
                   for t, name in entries)
    path.write_text('<?xml version="1.0"?>\n'
                    '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
                    f"  <Collection>\n{rows}  </Collection>\n</VTKFile>\n")
    return path


def run(*args):
    return subprocess.run([sys.executable, str(SCRIPT), *map(str, args)],
                          capture_output=True, text=True, cwd=ROOT)


def test_the_two_cubes_have_ten_boundary_faces():
    faces, owner = plot_mesh.boundary_faces(HEXES)
    # 2 × 6 faces, less the one face the cubes share, counted in both of them.
    assert faces.shape == (10, 4)
    assert sorted(np.bincount(owner).tolist()) == [5, 5]
    shared = {node(1, y, z) for y in (0, 1) for z in (0, 1)}
    assert all(set(f) != shared for f in faces.tolist())
    # Every outer face lies on one of the box's planes x = 0, 2; y = 0, 1; z = 0, 1.
    for f in faces:
        corners = POINTS[f]
        assert any(np.ptp(corners[:, a]) == 0 for a in range(3))


def test_the_fixture_reads_back_with_its_lines_and_arrays(tmp_path):
    snap = plot_mesh.read_snapshot(write_snapshot(tmp_path / "mesh_00000.vtu"))
    np.testing.assert_array_equal(snap["hexes"], HEXES)
    np.testing.assert_array_equal(snap["lines"], LINES)
    assert snap["line_data"]["part"].tolist() == [-1]
    assert snap["line_data"]["axial_force"].tolist() == [12.5]
    assert snap["hex_data"]["von_mises"].tolist() == [100.0, 300.0]


@pytest.mark.parametrize("field,view", [("von_mises", "flexion"), ("displacement", "all"),
                                        ("volume_ratio", "flexion")])
def test_it_writes_a_png_that_is_not_blank(tmp_path, field, view):
    vtu = write_snapshot(tmp_path / "mesh_00003.vtu")
    out = tmp_path / "figure.png"
    result = run(vtu, "--field", field, "--view", view, "--out", out)
    assert result.returncode == 0, result.stderr
    assert out.read_bytes()[:8] == PNG_SIGNATURE
    image = matplotlib.image.imread(out)[:, :, :3]
    background = image[0, 0]
    assert np.abs(image - background).max(axis=2).max() > 0.5
    # Faces and the muscle are in colour; the text and axes around them are grey.
    coloured = (image.max(axis=2) - image.min(axis=2)) > 0.3
    assert coloured.sum() > 500
    # Written through a temporary file, renamed into place: nothing else is left.
    assert sorted(p.name for p in tmp_path.iterdir()) == ["figure.png", "mesh_00003.vtu"]


def test_a_pvd_gives_the_snapshot_nearest_to_the_time(tmp_path):
    write_snapshot(tmp_path / "mesh_00000.vtu")
    write_snapshot(tmp_path / "mesh_00001.vtu", scale=2.0)
    pvd = write_pvd(tmp_path / "mesh.pvd", [(0, "mesh_00000.vtu"), (0.01, "mesh_00001.vtu")])
    series = plot_mesh.read_pvd(pvd)
    assert series == [(0.0, tmp_path / "mesh_00000.vtu"), (0.01, tmp_path / "mesh_00001.vtu")]
    assert plot_mesh.pick_snapshot(series, 0.004)[1].name == "mesh_00000.vtu"
    assert plot_mesh.pick_snapshot(series, 0.006)[1].name == "mesh_00001.vtu"
    assert plot_mesh.pick_snapshot(series, -1.0)[1].name == "mesh_00000.vtu"
    assert plot_mesh.pick_snapshot(series, 5.0)[1].name == "mesh_00001.vtu"
    assert plot_mesh.pick_snapshot(series, 0.005) == (0.0, tmp_path / "mesh_00000.vtu")
    assert plot_mesh.pick_snapshot(series) == (0.01, tmp_path / "mesh_00001.vtu")
    # The time of a snapshot given on its own comes from the mesh.pvd beside it.
    assert plot_mesh.time_beside(tmp_path / "mesh_00001.vtu") == 0.01

    result = run(pvd, "--time", "0.004", "--out", tmp_path / "first.png")
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "first.png").read_bytes()[:8] == PNG_SIGNATURE


def error_cases(tmp_path):
    vtu = write_snapshot(tmp_path / "mesh_00000.vtu")
    text = tmp_path / "notes.vtu"
    text.write_text("not xml at all\n")
    polydata = tmp_path / "surface.vtu"
    polydata.write_text('<?xml version="1.0"?>\n<VTKFile type="PolyData" version="1.0">'
                        "<PolyData/></VTKFile>\n")
    empty_pvd = write_pvd(tmp_path / "empty.pvd", [])
    truncated = tmp_path / "mesh_00001.vtu"
    truncated.write_bytes(vtu.read_bytes()[:600])
    return [
        ("missing", tmp_path / "nowhere.vtu", [], tmp_path / "nowhere.vtu"),
        ("not xml", text, [], text),
        ("not an unstructured grid", polydata, [], polydata),
        ("truncated", truncated, [], truncated),
        ("pvd without datasets", empty_pvd, [], empty_pvd),
        ("unknown field", vtu, ["--field", "pressure"], vtu),
        ("pvd naming a missing file", write_pvd(tmp_path / "gone.pvd", [(0, "gone.vtu")]),
         [], tmp_path / "gone.vtu"),
    ]


def test_each_error_exits_1_with_one_line_naming_the_file(tmp_path):
    for what, path, extra, named in error_cases(tmp_path):
        out = tmp_path / "out.png"
        result = run(path, *extra, "--out", out)
        assert result.returncode == 1, (what, result.stderr)
        lines = result.stderr.splitlines()
        assert len(lines) == 1, (what, result.stderr)
        assert lines[0].startswith("plot_mesh.py: "), (what, lines[0])
        assert str(named) in lines[0], (what, lines[0])
        assert not out.exists(), what
    assert not [p for p in tmp_path.iterdir() if p.suffix == ".tmp" or p.suffix == ".png"]
