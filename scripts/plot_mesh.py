#!/usr/bin/env python3
"""Render one snapshot of the deformable arm's mesh series to a PNG, without ParaView.

Usage:
  scripts/plot_mesh.py FILE.vtu|mesh.pvd [--time T] [--field FIELD] [--out OUT.png]
                       [--view flexion|all]

FILE.vtu is one snapshot that `armsim run … --lower-arm deformable` writes into
`<out>/sim<id>/mesh/` (docs/armsim.md, "Mesh files"); given the series file
mesh.pvd instead, the snapshot whose time is nearest to --time is drawn (default:
the last one).

The picture shows the flesh's outer surface (the faces of the hexahedra that belong
to one hexahedron only), projected on the flexion plane and drawn back to front,
each face coloured by FIELD:
  von_mises              the face's element, Pa (the default)
  strain_energy_density  the face's element, J/m³
  volume_ratio           the face's element, J = current / reference volume
  displacement           |u| averaged over the face's four nodes, m
and, on top, the line cells: muscle paths (part −1) in red, their width growing
with their tension when the file has `axial_force`, and the bone beams (part ≥ 0)
in dark grey. Snapshots written before the line cells existed (hexahedra only)
are drawn without them.

The flexion plane is taken as the plane of two global axes of arm.json's frame:
the global axis along which the points extend least is dropped, and the view
looks along it. For the arm in its driving posture that is the y axis, 11° from the elbow
axis, so the picture is the x–z plane seen from −y (the lateral side).
Global axes rather than the principal axes of the points: the forearm is a tube
whose two thin directions spread almost equally, and in some snapshots the plane of
the two largest principal spreads holds the forearm and the elbow axis, not the
flexion plane. The global axes also keep every snapshot in the same view and label
the axes with coordinates a reader can look up.

--view all adds a second projection (the plane of the widest and the dropped axis)
and a 3-D view.

The PNG is written to a temporary file beside OUT and renamed onto it, so a failed
run leaves the previous file or none. Default OUT: the snapshot's name with .png,
beside it. Errors give exit code 1 and one line on stderr naming the file.
"""
import argparse
import os
import sys
import tempfile
import textwrap
import xml.etree.ElementTree as ET
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import meshio.vtu  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection, PolyCollection  # noqa: E402
from matplotlib.colors import Normalize, TwoSlopeNorm  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection  # noqa: E402

PROG = "plot_mesh.py"

# name -> (label on the colour bar, on cells or points)
FIELDS = {
    "von_mises": ("von Mises stress [Pa]", "cell"),
    "displacement": ("|displacement| [m] (mean of the face's nodes)", "point"),
    "strain_energy_density": ("strain energy density [J/m³]", "cell"),
    "volume_ratio": ("volume ratio J [–]", "cell"),
}

# The six faces of a VTK_HEXAHEDRON as its local node numbers (nodes 0–3 one end
# quad, 4–7 the other, 4 + i opposite i), each listed outward by the right-hand rule.
HEX_FACES = np.array([
    [0, 3, 2, 1], [4, 5, 6, 7],
    [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7],
])

AXIS_NAMES = "xyz"
MUSCLE_COLOUR = "#d62728"
BONE_COLOUR = "#3a3a3a"


class InputError(Exception):
    """A problem with an input file: reported as `plot_mesh.py: <path>: <what>`."""

    def __init__(self, path, what):
        super().__init__(f"{path}: {what}")


# ---------------------------------------------------------------- input files

def vtk_file_type(path):
    """The `type` attribute of a VTK XML file's root element (UnstructuredGrid,
    Collection, …); reads only up to the root element."""
    path = Path(path)
    if not path.exists():
        raise InputError(path, "no such file")
    if not path.is_file():
        raise InputError(path, "not a file")
    try:
        for _, elem in ET.iterparse(path, events=("start",)):
            if elem.tag != "VTKFile":
                raise InputError(path, f"not a VTK XML file (root element <{elem.tag}>)")
            return elem.get("type", "")
    except ET.ParseError as e:
        raise InputError(path, f"not a VTK XML file ({e})") from None
    except OSError as e:
        raise InputError(path, e.strerror or str(e)) from None
    raise InputError(path, "not a VTK XML file (empty)")


def read_pvd(path):
    """The datasets of a `.pvd` collection as [(time_s, path)], paths resolved
    against the collection's folder, in the file's order."""
    path = Path(path)
    kind = vtk_file_type(path)
    if kind != "Collection":
        raise InputError(path, f"not a VTK collection (.pvd): VTKFile type {kind!r}")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise InputError(path, f"not a VTK XML file ({e})") from None
    series = []
    for ds in root.iter("DataSet"):
        name, step = ds.get("file"), ds.get("timestep")
        if not name:
            raise InputError(path, "a DataSet without a file attribute")
        try:
            t = float(step)
        except (TypeError, ValueError):
            raise InputError(path, f"DataSet {name}: timestep {step!r} is not a number") from None
        series.append((t, path.parent / name))
    if not series:
        raise InputError(path, "no datasets")
    return series


def pick_snapshot(series, time=None):
    """The (time, path) of `series` nearest to `time` (the earlier one on a tie);
    without a time, the latest one."""
    if time is None:
        return max(reversed(series), key=lambda s: s[0])
    return min(series, key=lambda s: abs(s[0] - time))


def time_beside(vtu):
    """The time that a mesh.pvd in the snapshot's folder gives it, or None."""
    pvd = Path(vtu).parent / "mesh.pvd"
    if not pvd.is_file():
        return None
    try:
        series = read_pvd(pvd)
    except (InputError, OSError):
        return None
    for t, p in series:
        if p.name == Path(vtu).name:
            return t
    return None


def read_snapshot(path):
    """The hexahedra and line cells of a snapshot with their arrays.

    Returns a dict: points (N, 3); point_data {name: array}; hexes (H, 8) node
    indices and hex_data {name: (H,)}; lines (L, 2) and line_data {name: (L,)}.
    An array the file does not have is absent from the dicts."""
    path = Path(path)
    kind = vtk_file_type(path)
    if kind != "UnstructuredGrid":
        raise InputError(path, f"not a VTU unstructured grid: VTKFile type {kind!r}")
    try:
        # The VTU reader itself: meshio.read would print a ReadError and exit.
        mesh = meshio.vtu.read(path)
    except Exception as e:  # meshio raises many kinds; any of them means a bad file
        first = str(e).strip().splitlines()
        why = first[0] if first else "malformed or truncated"
        raise InputError(path, f"cannot read it as VTU: {why} (meshio: {type(e).__name__})") \
            from None
    blocks = {"hexahedron": [], "line": []}
    for b, block in enumerate(mesh.cells):
        if block.type in blocks:
            blocks[block.type].append(b)

    def gather(kind, width):
        idx = blocks[kind]
        if not idx:
            return np.zeros((0, width), dtype=np.int64), {}
        # meshio 5.3 returns vtkio's UInt64 connectivity as float64 (it adds the
        # piece's int64 point offset, and uint64 + int64 promotes to float64); node
        # numbers are far below 2**53, so the cast back is exact.
        cells = np.concatenate([mesh.cells[b].data for b in idx]).astype(np.int64)
        data = {name: np.concatenate([np.asarray(arrays[b]).reshape(-1) for b in idx])
                for name, arrays in mesh.cell_data.items()}
        return cells, data

    hexes, hex_data = gather("hexahedron", 8)
    lines, line_data = gather("line", 2)
    if len(hexes) == 0:
        raise InputError(path, "no hexahedra (VTK_HEXAHEDRON cells) to draw")
    return {
        "points": np.asarray(mesh.points, dtype=float),
        "point_data": {k: np.asarray(v, dtype=float) for k, v in mesh.point_data.items()},
        "hexes": hexes, "hex_data": hex_data,
        "lines": lines, "line_data": line_data,
    }


# ---------------------------------------------------------------- geometry

def boundary_faces(hexes):
    """The quads of the hexahedra that belong to exactly one of them.

    Returns (faces (F, 4) node indices in the owning hexahedron's outward order,
    owner (F,) the index of that hexahedron)."""
    hexes = np.asarray(hexes, dtype=np.int64)
    faces = hexes[:, HEX_FACES].reshape(-1, 4)
    owner = np.repeat(np.arange(len(hexes)), len(HEX_FACES))
    # A face shared by two hexahedra has the same four nodes in both, in another order.
    _, inverse, counts = np.unique(np.sort(faces, axis=1), axis=0,
                                   return_inverse=True, return_counts=True)
    once = counts[inverse.reshape(-1)] == 1
    return faces[once], owner[once]


def view_axes(points):
    """(right, up, depth) global axis numbers of the flexion view: the axis along
    which the points extend least is the depth; the other two in index order, so that the view is
    not mirrored when it looks from the negative side of e_right × e_up."""
    spread = np.ptp(points, axis=0)
    depth = int(np.argmin(spread))
    right, up = (a for a in range(3) if a != depth)
    return right, up, depth


def view_label(right, up, depth):
    """Which side the view (right, up) looks from: e_right × e_up points at the viewer."""
    sign = np.cross(np.eye(3)[right], np.eye(3)[up])[depth]
    return ("+" if sign > 0 else "−") + AXIS_NAMES[depth], sign


# ---------------------------------------------------------------- drawing

def face_values(snap, field, faces, owner):
    if FIELDS[field][1] == "point":
        u = snap["point_data"][field]
        mag = np.linalg.norm(u.reshape(len(u), -1), axis=1)
        return mag[faces].mean(axis=1)
    return snap["hex_data"][field][owner]


def colour_norm(field, values):
    finite = values[np.isfinite(values)]
    lo, hi = (finite.min(), finite.max()) if finite.size else (0.0, 1.0)
    if field == "volume_ratio":
        # Centred on J = 1 so that compression and dilation get opposite colours.
        half = max(abs(lo - 1.0), abs(hi - 1.0), 1e-12)
        return TwoSlopeNorm(vcenter=1.0, vmin=1.0 - half, vmax=1.0 + half), "coolwarm"
    if hi <= lo:
        hi = lo + (abs(lo) or 1.0) * 1e-9
    return Normalize(lo, hi), "viridis"


def line_styles(snap):
    """Segments (L, 2) node pairs split into muscles and bones, with the muscles'
    line widths (tension, N, sets the width when the file has axial_force)."""
    lines, data = snap["lines"], snap["line_data"]
    if len(lines) == 0 or "part" not in data:
        return None
    part = data["part"]
    muscle = part == -1
    force = data.get("axial_force")
    widths = np.full(int(muscle.sum()), 1.2)
    fmax = None
    if force is not None:
        tension = np.clip(np.nan_to_num(force[muscle]), 0.0, None)
        fmax = float(tension.max()) if tension.size else 0.0
        if fmax > 0:
            widths = 0.7 + 3.3 * tension / fmax
    return {"muscles": lines[muscle], "bones": lines[~muscle], "widths": widths,
            "fmax": fmax}


def draw_projection(ax, snap, faces, colours, right, up, depth, styles):
    pts = snap["points"]
    _, towards_viewer = view_label(right, up, depth)
    # Painter's order: the face farthest from the viewer first.
    dist = -towards_viewer * pts[faces, depth].mean(axis=1)
    order = np.argsort(-dist, kind="stable")
    quads = pts[faces[order]][:, :, [right, up]]
    ax.add_collection(PolyCollection(quads, facecolors=colours[order],
                                     edgecolors=(0, 0, 0, 0.25), linewidths=0.2))
    if styles is not None:
        if len(styles["bones"]):
            ax.add_collection(LineCollection(pts[styles["bones"]][:, :, [right, up]],
                                             colors=BONE_COLOUR, linewidths=3.5,
                                             capstyle="round", zorder=3))
        if len(styles["muscles"]):
            ax.add_collection(LineCollection(pts[styles["muscles"]][:, :, [right, up]],
                                             colors=MUSCLE_COLOUR,
                                             linewidths=styles["widths"],
                                             capstyle="round", zorder=4))
    seen = pts[np.unique(faces)]
    lo, hi = seen.min(axis=0), seen.max(axis=0)
    if styles is not None and len(snap["lines"]):
        used = pts[np.unique(snap["lines"])]
        lo, hi = np.minimum(lo, used.min(axis=0)), np.maximum(hi, used.max(axis=0))
    pad = 0.04 * (hi - lo).max()
    ax.set_xlim(lo[right] - pad, hi[right] + pad)
    ax.set_ylim(lo[up] - pad, hi[up] + pad)
    ax.set_aspect("equal")
    side, _ = view_label(right, up, depth)
    ax.set_xlabel(f"global {AXIS_NAMES[right]} [m]")
    ax.set_ylabel(f"global {AXIS_NAMES[up]} [m]")
    ax.set_title(f"{AXIS_NAMES[right]}–{AXIS_NAMES[up]} plane, seen from {side}",
                 fontsize=10)


def draw_3d(ax, snap, faces, colours, styles):
    pts = snap["points"]
    ax.add_collection3d(Poly3DCollection(pts[faces], facecolors=colours,
                                         edgecolors=(0, 0, 0, 0.15), linewidths=0.1))
    if styles is not None:
        if len(styles["bones"]):
            ax.add_collection3d(Line3DCollection(pts[styles["bones"]], colors=BONE_COLOUR,
                                                 linewidths=3.0))
        if len(styles["muscles"]):
            ax.add_collection3d(Line3DCollection(pts[styles["muscles"]], colors=MUSCLE_COLOUR,
                                                 linewidths=styles["widths"]))
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(hi - lo)
    ax.view_init(elev=20, azim=-60)
    for name, setter in zip(AXIS_NAMES, (ax.set_xlabel, ax.set_ylabel, ax.set_zlabel)):
        setter(f"{name} [m]", fontsize=8)
    ax.tick_params(labelsize=6)
    ax.set_title("3-D view (global axes)", fontsize=10)


def render(snap, field, view, title):
    """The figure of one snapshot."""
    faces, owner = boundary_faces(snap["hexes"])
    values = face_values(snap, field, faces, owner)
    norm, cmap_name = colour_norm(field, values)
    cmap = plt.get_cmap(cmap_name).with_extremes(bad="#bbbbbb")
    colours = cmap(norm(np.ma.masked_invalid(values)))
    styles = line_styles(snap)
    right, up, depth = view_axes(snap["points"])

    if view == "all":
        fig = plt.figure(figsize=(17, 6.2), layout="constrained")
        axes = [fig.add_subplot(1, 3, 1), fig.add_subplot(1, 3, 2),
                fig.add_subplot(1, 3, 3, projection="3d")]
        draw_projection(axes[0], snap, faces, colours, right, up, depth, styles)
        # Second projection: the widest axis with the one the first view looked along.
        spread = np.ptp(snap["points"], axis=0)
        widest = right if spread[right] >= spread[up] else up
        r2, u2 = sorted((widest, depth))
        d2 = 3 - r2 - u2
        draw_projection(axes[1], snap, faces, colours, r2, u2, d2, styles)
        draw_3d(axes[2], snap, faces, colours, styles)
    else:
        fig = plt.figure(figsize=(9, 6.8), layout="constrained")
        axes = [fig.add_subplot(1, 1, 1)]
        draw_projection(axes[0], snap, faces, colours, right, up, depth, styles)

    mappable = plt.cm.ScalarMappable(norm=norm, cmap=cmap)
    bar = fig.colorbar(mappable, ax=axes, shrink=0.8)
    bar.set_label(FIELDS[field][0])
    # An offset ("1e-5+1") would hide that the volume ratio is near 1.
    bar.ax.yaxis.get_major_formatter().set_useOffset(False)

    handles = []
    if styles is not None:
        if len(styles["muscles"]):
            text = "muscle path"
            if styles["fmax"] is not None:
                text += f" (width ∝ tension, widest {styles['fmax']:.3g} N)"
            handles.append(Line2D([], [], color=MUSCLE_COLOUR, lw=2.5, label=text))
        if len(styles["bones"]):
            handles.append(Line2D([], [], color=BONE_COLOUR, lw=3.5, label="bone beam"))
    if handles:
        axes[0].legend(handles=handles, loc="best", fontsize=8, framealpha=0.85)

    side, _ = view_label(right, up, depth)
    fig.suptitle(title)
    caption = (f"Flexion plane: global {AXIS_NAMES[right]}–{AXIS_NAMES[up]} (arm.json's "
               f"frame), seen from {side}, the points' axis of least extent (≈ the elbow "
               f"axis). Faces: the flesh's outer surface, {len(faces)} quads of "
               f"{len(snap['hexes'])} hexahedra, drawn back to front"
               + ("; lines drawn on top." if handles else "."))
    fig.supxlabel(textwrap.fill(caption, 150 if view == "all" else 110),
                  fontsize=7.5, color="#444444")
    return fig


def save_atomically(fig, out):
    out = Path(out)
    folder = out.parent if str(out.parent) else Path(".")
    if not folder.is_dir():
        raise InputError(out, f"folder {folder} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            fig.savefig(f, format="png", dpi=130)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, out)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


# ---------------------------------------------------------------- command line

def main(argv=None):
    parser = argparse.ArgumentParser(
        description="Render one VTU snapshot of the deformable arm's mesh to a PNG.")
    parser.add_argument("input", help="a snapshot mesh_<n>.vtu, or the series mesh.pvd")
    parser.add_argument("--time", type=float, help="with a .pvd: the snapshot nearest to "
                        "this simulated time [s] (default: the last one)")
    parser.add_argument("--field", default="von_mises",
                        help="colour of the faces: " + ", ".join(FIELDS) + " (default von_mises)")
    parser.add_argument("--out", help="the PNG to write (default: the snapshot's name with "
                        ".png, beside it)")
    parser.add_argument("--view", default="flexion", choices=("flexion", "all"),
                        help="flexion: the flexion plane; all: two projections and a 3-D view")
    args = parser.parse_args(argv)

    try:
        source = Path(args.input)
        kind = vtk_file_type(source)
        if kind == "Collection":
            t, vtu = pick_snapshot(read_pvd(source), args.time)
        else:
            if args.time is not None:
                raise InputError(source, "--time picks a snapshot of a .pvd series; "
                                         "this is one snapshot")
            vtu, t = source, time_beside(source)
        if args.field not in FIELDS:
            raise InputError(source, f"unknown field {args.field!r} (one of "
                                     + ", ".join(FIELDS) + ")")
        snap = read_snapshot(vtu)
        table = snap["point_data"] if FIELDS[args.field][1] == "point" else snap["hex_data"]
        if args.field not in table:
            raise InputError(vtu, f"has no {FIELDS[args.field][1]} array {args.field!r}")
        when = f"t = {t:.6g} s" if t is not None else "time unknown (no mesh.pvd lists it)"
        fig = render(snap, args.field, args.view, f"{Path(vtu).name}, {when}")
        out = Path(args.out) if args.out else Path(vtu).with_suffix(".png")
        save_atomically(fig, out)
        plt.close(fig)
    except InputError as e:
        print(f"{PROG}: {e}", file=sys.stderr)
        return 1
    except OSError as e:
        print(f"{PROG}: {e.filename or args.input}: {e.strerror or e}", file=sys.stderr)
        return 1
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
