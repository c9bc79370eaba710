//! Mesh files ParaView opens: one VTU snapshot of the deformed mesh per call
//! (`<prefix>_<nnnnn>.vtu`, VTK XML unstructured grid, binary inline, written with
//! `vtkio`) and the series `<prefix>.pvd` that lists them with their times.
//!
//! Every file is written atomically (`crate::io::atomic`), and the `.pvd` is
//! rewritten after each snapshot, so a run stopped at any point leaves a series
//! that opens, listing every snapshot completed so far.
//!
//! What a snapshot holds ([`MeshSnapshot`]): the current positions [m], point
//! arrays `displacement` [m] (from the model's initial positions) and `velocity`
//! [m/s]; hexahedra (VTK_HEXAHEDRON, 12) and two-node lines (VTK_LINE, 3): each
//! muscle's path and each bone beam, drawn from their own points (a beam's ends
//! are on rigid bodies, not nodes); cell arrays `part` (the index in
//! `Model::parts`, −1 for none), `element` (the model element index), `von_mises`
//! [Pa], `strain_energy_density` [J/m³ of reference volume] and `volume_ratio` (J)
//! — the three NaN on lines — and `axial_force` [N] (tension > 0; NaN on
//! hexahedra).

use std::io;
use std::ops::Range;
use std::path::{Path, PathBuf};

use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, Event};
use vtkio::model::{
    Attribute, Attributes, ByteOrder, CellType, Cells, DataSet, UnstructuredGridPiece, Version,
    VertexNumbers, Vtk,
};

use crate::fe::model::{Element, Model, ViaPoint};
use crate::fe::{SimError, Simulation};
use crate::io::{write_atomic, WriteError};
use nalgebra::Vector3;

/// A mesh file could not be made or written.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// Creating the folder or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    /// vtkio could not encode the snapshot.
    #[error("{}: {message}", path.display())]
    Vtk { path: PathBuf, message: String },
    /// The snapshot is inconsistent (array lengths, indices, times).
    #[error("mesh snapshot: {0}")]
    Invalid(String),
    /// Reading the state from the simulation failed.
    #[error(transparent)]
    Simulation(#[from] SimError),
}

impl From<WriteError> for MeshError {
    fn from(e: WriteError) -> MeshError {
        MeshError::Io {
            path: e.path,
            source: e.source,
        }
    }
}

/// The deformed mesh at one time. Points are numbered 0..n; the per-point arrays
/// have one entry per point, the per-hexahedron arrays one per entry of `hexes`,
/// and `cell_part` one per cell: the hexahedra first, then the lines.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MeshSnapshot {
    /// Simulation time [s].
    pub time: f64,
    /// Current positions [m].
    pub points: Vec<[f64; 3]>,
    /// Current − initial position [m].
    pub displacement: Vec<[f64; 3]>,
    /// Velocity [m/s].
    pub velocity: Vec<[f64; 3]>,
    /// Hexahedra, eight point indices each in the engine's node order (which is
    /// VTK's hexahedron order).
    pub hexes: Vec<[usize; 8]>,
    /// Two-node line cells (beams), point indices.
    pub lines: Vec<[usize; 2]>,
    /// The cell's part: its index in `Model::parts`, −1 for none. Hexahedra, then lines.
    pub cell_part: Vec<i32>,
    /// The model element each cell draws (a muscle or beam gives one line per
    /// segment). Hexahedra, then lines.
    pub cell_element: Vec<i32>,
    /// Von Mises stress of each hexahedron's Cauchy stress [Pa].
    pub von_mises: Vec<f64>,
    /// Strain energy per unit reference volume of each hexahedron [J/m³].
    pub strain_energy_density: Vec<f64>,
    /// Current / reference volume of each hexahedron.
    pub volume_ratio: Vec<f64>,
    /// Axial force of each line's element [N], tension > 0.
    pub axial_force: Vec<f64>,
}

impl MeshSnapshot {
    /// Gathers a snapshot from the simulation at its current time: the model nodes
    /// `nodes` become points 0..n in that order (positions, displacements from
    /// the model's initial positions, velocities), the hex8 model elements
    /// `hex_elements` the hexahedra (with their state from
    /// [`Simulation::solid_state`], which evaluates the forces if a step
    /// invalidated them), and each muscle or beam of `line_elements` a polyline
    /// of its own points after the nodes ([`Simulation::element_path`]), one line
    /// cell per segment. Every node a hexahedron uses must be in `nodes`.
    pub fn from_simulation(
        sim: &mut Simulation,
        nodes: &[usize],
        hex_elements: Range<usize>,
        line_elements: &[usize],
    ) -> Result<MeshSnapshot, MeshError> {
        let node_count = sim.model().nodes.len();
        // Model node → point index.
        let mut point_of = vec![usize::MAX; node_count];
        let mut snapshot = MeshSnapshot {
            time: sim.time(),
            ..MeshSnapshot::default()
        };
        for (i, &k) in nodes.iter().enumerate() {
            let (Some(x), Some(v)) = (sim.node_position(k), sim.node_velocity(k)) else {
                return Err(MeshError::Invalid(format!(
                    "node {k} does not exist (the model has {node_count} nodes)"
                )));
            };
            if point_of[k] != usize::MAX {
                return Err(MeshError::Invalid(format!("node {k} is listed twice")));
            }
            point_of[k] = i;
            let x0 = sim.model().nodes[k].position;
            snapshot.points.push(x.into());
            snapshot.displacement.push((x - x0).into());
            snapshot.velocity.push(v.into());
        }
        let point = |k: usize, cell: &str| -> Result<usize, MeshError> {
            match point_of.get(k) {
                Some(&i) if i != usize::MAX => Ok(i),
                _ => Err(MeshError::Invalid(format!(
                    "{cell} uses node {k}, which is not among the snapshot's nodes"
                ))),
            }
        };
        for e in hex_elements {
            let part = match sim.model().elements.get(e) {
                Some(Element::Hex8 { nodes, part, .. }) => {
                    let cell = format!("elements[{e}]");
                    let mut hex = [0; 8];
                    for (h, &k) in hex.iter_mut().zip(nodes.iter()) {
                        *h = point(k, &cell)?;
                    }
                    snapshot.hexes.push(hex);
                    part_index(sim, part.as_deref())
                }
                _ => {
                    return Err(MeshError::Invalid(format!(
                        "elements[{e}] is not a hex8 element"
                    )))
                }
            };
            snapshot.cell_part.push(part);
            snapshot.cell_element.push(e as i32);
            let state = sim.solid_state(e)?;
            snapshot.von_mises.push(state.von_mises);
            snapshot
                .strain_energy_density
                .push(state.strain_energy_density);
            snapshot.volume_ratio.push(state.volume_ratio);
        }
        for &e in line_elements {
            let not_a_line =
                || MeshError::Invalid(format!("elements[{e}] is not a muscle or a beam"));
            let (initial, part) = initial_line(sim.model(), e).ok_or_else(not_a_line)?;
            let part = part_index(sim, part.as_deref());
            let path = sim.element_path(e).ok_or_else(not_a_line)?;
            let force = sim.element_force(e)?;
            let first = snapshot.points.len();
            for (p, x0) in path.iter().zip(&initial) {
                snapshot.points.push(p.position.into());
                snapshot.displacement.push((p.position - x0).into());
                snapshot.velocity.push(p.velocity.into());
            }
            for s in 1..path.len() {
                snapshot.lines.push([first + s - 1, first + s]);
                snapshot.cell_part.push(part);
                snapshot.cell_element.push(e as i32);
                snapshot.axial_force.push(force);
            }
        }
        Ok(snapshot)
    }

    /// Checks that the arrays have matching lengths, the cells name existing
    /// points and the time is finite.
    pub fn validate(&self) -> Result<(), MeshError> {
        let n = self.points.len();
        let h = self.hexes.len();
        let lengths = [
            ("displacement", self.displacement.len(), n),
            ("velocity", self.velocity.len(), n),
            ("cell_part", self.cell_part.len(), h + self.lines.len()),
            (
                "cell_element",
                self.cell_element.len(),
                h + self.lines.len(),
            ),
            ("axial_force", self.axial_force.len(), self.lines.len()),
            ("von_mises", self.von_mises.len(), h),
            ("strain_energy_density", self.strain_energy_density.len(), h),
            ("volume_ratio", self.volume_ratio.len(), h),
        ];
        for (name, len, expected) in lengths {
            if len != expected {
                return Err(MeshError::Invalid(format!(
                    "{name} has {len} entries, expected {expected}"
                )));
            }
        }
        let cells = self
            .hexes
            .iter()
            .map(|c| &c[..])
            .chain(self.lines.iter().map(|c| &c[..]));
        for (c, cell) in cells.enumerate() {
            if let Some(&k) = cell.iter().find(|&&k| k >= n) {
                return Err(MeshError::Invalid(format!(
                    "cell {c} uses point {k}, but there are {n} points"
                )));
            }
        }
        if !self.time.is_finite() {
            return Err(MeshError::Invalid(format!(
                "time {} is not finite",
                self.time
            )));
        }
        Ok(())
    }

    /// The snapshot as a vtkio unstructured grid (Float64 arrays, little endian).
    fn to_vtk(&self) -> Vtk {
        let flat = |v: &[[f64; 3]]| v.iter().flatten().copied().collect::<Vec<f64>>();
        let mut connectivity = Vec::with_capacity(8 * self.hexes.len() + 2 * self.lines.len());
        let mut offsets = Vec::with_capacity(self.hexes.len() + self.lines.len());
        let mut types = Vec::with_capacity(offsets.capacity());
        let cells = self
            .hexes
            .iter()
            .map(|c| (&c[..], CellType::Hexahedron))
            .chain(self.lines.iter().map(|c| (&c[..], CellType::Line)));
        for (cell, kind) in cells {
            connectivity.extend(cell.iter().map(|&k| k as u64));
            offsets.push(connectivity.len() as u64);
            types.push(kind);
        }
        // Per-hexahedron values, NaN on the lines.
        let per_cell = |v: &[f64]| {
            let mut all = v.to_vec();
            all.resize(self.cell_part.len(), f64::NAN);
            all
        };
        let piece = UnstructuredGridPiece {
            points: flat(&self.points).into(),
            cells: Cells {
                cell_verts: VertexNumbers::XML {
                    connectivity,
                    offsets,
                },
                types,
            },
            data: Attributes {
                point: vec![
                    Attribute::vectors("displacement").with_data(flat(&self.displacement)),
                    Attribute::vectors("velocity").with_data(flat(&self.velocity)),
                ],
                // The first is the active scalar ParaView colours by at first.
                cell: vec![
                    Attribute::scalars("von_mises", 1).with_data(per_cell(&self.von_mises)),
                    Attribute::scalars("strain_energy_density", 1)
                        .with_data(per_cell(&self.strain_energy_density)),
                    Attribute::scalars("volume_ratio", 1).with_data(per_cell(&self.volume_ratio)),
                    Attribute::scalars("axial_force", 1).with_data(
                        std::iter::repeat_n(f64::NAN, self.hexes.len())
                            .chain(self.axial_force.iter().copied())
                            .collect::<Vec<f64>>(),
                    ),
                    Attribute::scalars("part", 1).with_data(self.cell_part.clone()),
                    Attribute::scalars("element", 1).with_data(self.cell_element.clone()),
                ],
            },
        };
        Vtk {
            version: Version::new_xml(1, 0),
            title: String::new(),
            byte_order: ByteOrder::LittleEndian,
            data: DataSet::inline(piece),
            file_path: None,
        }
    }
}

/// The line of muscle or beam element `e` in the model's initial configuration
/// (the points [`Simulation::element_path`] gives, in its order) and its part.
fn initial_line(model: &Model, e: usize) -> Option<(Vec<Vector3<f64>>, Option<String>)> {
    let node = |k: usize| model.nodes.get(k).map(|n| n.position);
    match model.elements.get(e)? {
        Element::Muscle {
            origin,
            insertion,
            via,
            part,
            ..
        } => {
            let mut line = vec![node(*origin)?];
            for v in via {
                line.push(match v {
                    ViaPoint::Node { node: k } => node(*k)?,
                    ViaPoint::Body { position, .. } => *position,
                });
            }
            line.push(node(*insertion)?);
            Some((line, part.clone()))
        }
        Element::Beam { ends, part, .. } => Some((ends.to_vec(), part.clone())),
        _ => None,
    }
}

/// The index of part `name` in the model's parts, −1 for none.
fn part_index(sim: &Simulation, name: Option<&str>) -> i32 {
    name.and_then(|n| sim.model().parts.iter().position(|p| p == n))
        .map_or(-1, |i| i as i32)
}

/// Writes `snapshot` to `path` (a `.vtu`), atomically.
pub fn write_vtu(path: &Path, snapshot: &MeshSnapshot) -> Result<(), MeshError> {
    snapshot.validate()?;
    let mut bytes = Vec::new();
    snapshot
        .to_vtk()
        .write_xml(&mut bytes)
        .map_err(|e| MeshError::Vtk {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
    write_atomic(path, &bytes)?;
    Ok(())
}

/// The `.pvd` collection listing `entries` (time, file name relative to the
/// `.pvd`), in that order.
fn pvd_bytes(entries: &[(f64, String)]) -> io::Result<Vec<u8>> {
    let mut w = quick_xml::Writer::new_with_indent(Vec::new(), b' ', 2);
    w.write_event(Event::Decl(BytesDecl::new("1.0", None, None)))?;
    w.write_event(Event::Start(BytesStart::new("VTKFile").with_attributes([
        ("type", "Collection"),
        ("version", "0.1"),
        ("byte_order", "LittleEndian"),
    ])))?;
    w.write_event(Event::Start(BytesStart::new("Collection")))?;
    for (time, file) in entries {
        // `{}` of an f64 is the shortest text that reads back to the same value.
        let time = time.to_string();
        w.write_event(Event::Empty(BytesStart::new("DataSet").with_attributes([
            ("timestep", time.as_str()),
            ("group", ""),
            ("part", "0"),
            ("file", file.as_str()),
        ])))?;
    }
    w.write_event(Event::End(BytesEnd::new("Collection")))?;
    w.write_event(Event::End(BytesEnd::new("VTKFile")))?;
    let mut bytes = w.into_inner();
    bytes.push(b'\n');
    Ok(bytes)
}

/// A time series of snapshots in one folder: `<prefix>_<nnnnn>.vtu` (n from 0,
/// zero-padded to five digits) and `<prefix>.pvd`, which ParaView opens as one
/// data set with a time axis.
#[derive(Clone, Debug)]
pub struct MeshSeries {
    dir: PathBuf,
    prefix: String,
    /// (time, file name) of every snapshot written, in order.
    entries: Vec<(f64, String)>,
}

impl MeshSeries {
    /// A new, empty series in `dir` (created if missing) named `prefix`.
    pub fn new(dir: impl Into<PathBuf>, prefix: &str) -> Result<MeshSeries, MeshError> {
        let dir = dir.into();
        if prefix.is_empty() || prefix.contains(['/', '\\']) {
            return Err(MeshError::Invalid(format!(
                "series prefix \"{prefix}\" must be a non-empty file name"
            )));
        }
        std::fs::create_dir_all(&dir).map_err(|source| MeshError::Io {
            path: dir.clone(),
            source,
        })?;
        // What a killed run left half-written (never under a snapshot's name).
        crate::io::remove_stale_temporaries(&dir)?;
        Ok(MeshSeries {
            dir,
            prefix: prefix.to_string(),
            entries: Vec::new(),
        })
    }

    /// Writes the next snapshot and rewrites the `.pvd` to list it; returns the
    /// snapshot's path. Times must increase from snapshot to snapshot.
    pub fn write(&mut self, snapshot: &MeshSnapshot) -> Result<PathBuf, MeshError> {
        snapshot.validate()?;
        if let Some(&(last, _)) = self.entries.last() {
            if snapshot.time <= last {
                return Err(MeshError::Invalid(format!(
                    "time {} does not follow the last snapshot's {last}",
                    snapshot.time
                )));
            }
        }
        let name = format!("{}_{:05}.vtu", self.prefix, self.entries.len());
        let path = self.dir.join(&name);
        write_vtu(&path, snapshot)?;
        self.entries.push((snapshot.time, name));
        let pvd = self.pvd_path();
        let bytes = pvd_bytes(&self.entries).map_err(|source| MeshError::Io {
            path: pvd.clone(),
            source,
        })?;
        write_atomic(&pvd, &bytes)?;
        Ok(path)
    }

    /// The series file, `<dir>/<prefix>.pvd`.
    pub fn pvd_path(&self) -> PathBuf {
        self.dir.join(format!("{}.pvd", self.prefix))
    }

    /// The folder of the series.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// (time [s], file name) of every snapshot written so far, in order.
    pub fn entries(&self) -> &[(f64, String)] {
        &self.entries
    }
}

/// Writes a snapshot of the same mesh every `every` seconds of simulated time
/// (the first at the first call), for a run loop to call after each of its steps.
#[derive(Clone, Debug)]
pub struct PeriodicMeshWriter {
    series: MeshSeries,
    every: f64,
    next: f64,
    nodes: Vec<usize>,
    hexes: Range<usize>,
    lines: Vec<usize>,
}

impl PeriodicMeshWriter {
    /// A series `mesh.pvd` in `dir` of model nodes `nodes`, hex8 elements `hexes`
    /// and the muscles and beams `lines` (see [`MeshSnapshot::from_simulation`]).
    pub fn new(
        dir: impl Into<PathBuf>,
        every: f64,
        nodes: Vec<usize>,
        hexes: Range<usize>,
        lines: Vec<usize>,
    ) -> Result<PeriodicMeshWriter, MeshError> {
        if !(every.is_finite() && every > 0.0) {
            return Err(MeshError::Invalid(format!(
                "mesh interval {every} s must be > 0"
            )));
        }
        Ok(PeriodicMeshWriter {
            series: MeshSeries::new(dir, "mesh")?,
            every,
            next: 0.0,
            nodes,
            hexes,
            lines,
        })
    }

    /// Writes a snapshot if the simulation has reached the next output time (within
    /// a millionth of the interval, so that runs landing on multiples of it write
    /// there).
    pub fn observe(&mut self, sim: &mut Simulation) -> Result<(), MeshError> {
        if sim.time() + 1e-6 * self.every < self.next {
            return Ok(());
        }
        let snapshot =
            MeshSnapshot::from_simulation(sim, &self.nodes, self.hexes.clone(), &self.lines)?;
        self.series.write(&snapshot)?;
        while self.next <= sim.time() + 1e-6 * self.every {
            self.next += self.every;
        }
        Ok(())
    }

    pub fn series(&self) -> &MeshSeries {
        &self.series
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::test_models::stretching_block;
    use quick_xml::events::Event;
    use vtkio::model::{IOBuffer, Piece};

    /// Two unit cubes side by side along x (points 0–11, the shared face 1-2-5-6 ↔
    /// 8-9-10-11 numbering below) and one line from point 0 to point 11, with
    /// arrays whose every value is distinct.
    fn two_cubes() -> MeshSnapshot {
        let mut points = Vec::new();
        for z in [0.0, 1.0] {
            for (x, y) in [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)] {
                points.push([x, y, z]);
            }
        }
        for z in [0.0, 1.0] {
            for y in [0.0, 1.0] {
                points.push([2.0, y, z]);
            }
        }
        // 8: (2,0,0) 9: (2,1,0) 10: (2,0,1) 11: (2,1,1)
        let n = points.len();
        MeshSnapshot {
            time: 0.25,
            displacement: (0..n).map(|i| [i as f64, 0.5, -1e-3 * i as f64]).collect(),
            velocity: (0..n).map(|i| [0.0, -(i as f64), 2.5]).collect(),
            points,
            hexes: vec![[0, 1, 2, 3, 4, 5, 6, 7], [1, 8, 9, 2, 5, 10, 11, 6]],
            lines: vec![[0, 11]],
            cell_part: vec![1, 0, -1],
            cell_element: vec![3, 4, 7],
            axial_force: vec![-2.5],
            von_mises: vec![1.5e3, 2.25e4],
            strain_energy_density: vec![12.0, 0.125],
            volume_ratio: vec![1.01, 0.98],
        }
    }

    /// The one inline piece of an unstructured grid read back from `path`.
    fn read_back(path: &Path) -> UnstructuredGridPiece {
        let vtk = Vtk::import(path).unwrap();
        match vtk.data {
            DataSet::UnstructuredGrid { mut pieces, .. } => {
                assert_eq!(pieces.len(), 1);
                match pieces.remove(0) {
                    Piece::Inline(piece) => *piece,
                    other => panic!("{other:?}"),
                }
            }
            other => panic!("{other:?}"),
        }
    }

    fn array<'a>(attributes: &'a [Attribute], name: &str) -> &'a IOBuffer {
        attributes
            .iter()
            .find_map(|a| match a {
                Attribute::DataArray(d) if d.name == name => Some(&d.data),
                _ => None,
            })
            .unwrap_or_else(|| panic!("no array {name}"))
    }

    fn flat(v: &[[f64; 3]]) -> Vec<f64> {
        v.iter().flatten().copied().collect()
    }

    /// The (timestep, file) of every DataSet in a .pvd, read with a plain XML
    /// reader (not the writer's code); also checks the root is a Collection.
    fn pvd_entries(path: &Path) -> Vec<(f64, String)> {
        let text = std::fs::read_to_string(path).unwrap();
        let mut reader = quick_xml::Reader::from_str(&text);
        let (mut entries, mut root) = (Vec::new(), None);
        loop {
            match reader.read_event().unwrap() {
                Event::Start(e) | Event::Empty(e) => {
                    let attr = |name: &str| {
                        e.try_get_attribute(name)
                            .unwrap()
                            .map(|a| a.unescape_value().unwrap().into_owned())
                    };
                    match e.name().as_ref() {
                        b"VTKFile" => root = attr("type"),
                        b"DataSet" => entries.push((
                            attr("timestep").unwrap().parse().unwrap(),
                            attr("file").unwrap(),
                        )),
                        _ => {}
                    }
                }
                Event::Eof => break,
                _ => {}
            }
        }
        assert_eq!(root.as_deref(), Some("Collection"));
        entries
    }

    #[test]
    fn a_two_element_snapshot_reads_back_with_vtkio() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("two.vtu");
        let snapshot = two_cubes();
        write_vtu(&path, &snapshot).unwrap();
        let piece = read_back(&path);

        assert_eq!(
            piece.points.cast_into::<f64>().unwrap(),
            flat(&snapshot.points)
        );
        let (connectivity, offsets) = match &piece.cells.cell_verts {
            VertexNumbers::XML {
                connectivity,
                offsets,
            } => (connectivity.clone(), offsets.clone()),
            VertexNumbers::Legacy { .. } => panic!("legacy cells in a .vtu"),
        };
        assert_eq!(
            connectivity,
            [0, 1, 2, 3, 4, 5, 6, 7, 1, 8, 9, 2, 5, 10, 11, 6, 0, 11]
        );
        assert_eq!(offsets, [8, 16, 18]);
        // VTK_HEXAHEDRON = 12, VTK_LINE = 3.
        let types: Vec<u8> = piece.cells.types.iter().map(|&t| t as u8).collect();
        assert_eq!(types, [12, 12, 3]);

        let point = &piece.data.point;
        assert_eq!(
            array(point, "displacement").cast_into::<f64>().unwrap(),
            flat(&snapshot.displacement)
        );
        assert_eq!(
            array(point, "velocity").cast_into::<f64>().unwrap(),
            flat(&snapshot.velocity)
        );
        let cell = &piece.data.cell;
        assert_eq!(array(cell, "part").cast_into::<i32>().unwrap(), [1, 0, -1]);
        assert_eq!(
            array(cell, "element").cast_into::<i32>().unwrap(),
            [3, 4, 7]
        );
        let values = |name: &str| array(cell, name).cast_into::<f64>().unwrap();
        let force = values("axial_force");
        assert!(force[0].is_nan() && force[1].is_nan(), "{force:?}");
        assert_eq!(force[2], -2.5);
        for (name, expected) in [
            ("von_mises", [1.5e3, 2.25e4]),
            ("strain_energy_density", [12.0, 0.125]),
            ("volume_ratio", [1.01, 0.98]),
        ] {
            let v = values(name);
            assert_eq!(v[..2], expected, "{name}");
            assert!(v[2].is_nan(), "{name} on the line: {}", v[2]);
        }
    }

    #[test]
    fn the_pvd_lists_every_snapshot_with_its_time_in_order() {
        let dir = tempfile::tempdir().unwrap();
        let mut series = MeshSeries::new(dir.path().join("mesh"), "arm").unwrap();
        let mut snapshot = two_cubes();
        snapshot.time = 0.0;
        let first = series.write(&snapshot).unwrap();
        let pvd = series.pvd_path();
        assert_eq!(pvd, dir.path().join("mesh/arm.pvd"));
        assert_eq!(pvd_entries(&pvd), [(0.0, "arm_00000.vtu".to_string())]);
        snapshot.time = 0.01;
        snapshot.points[3][2] += 1e-3;
        let second = series.write(&snapshot).unwrap();
        let listed = pvd_entries(&pvd);
        assert_eq!(
            listed,
            [
                (0.0, "arm_00000.vtu".to_string()),
                (0.01, "arm_00001.vtu".to_string())
            ]
        );
        assert_eq!(series.entries(), &listed[..]);
        // Both files are there, each with its own snapshot, and nothing else (no
        // temporary file left).
        // Point 3's z, 0 then 1 mm.
        assert_eq!(
            read_back(&first).points.cast_into::<f64>().unwrap()[11],
            0.0
        );
        assert_eq!(
            read_back(&second).points.cast_into::<f64>().unwrap()[11],
            1e-3
        );
        let mut names: Vec<String> = std::fs::read_dir(series.dir())
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        names.sort();
        assert_eq!(names, ["arm.pvd", "arm_00000.vtu", "arm_00001.vtu"]);
    }

    #[test]
    fn snapshot_file_names_carry_the_zero_padded_index() {
        let dir = tempfile::tempdir().unwrap();
        let mut series = MeshSeries::new(dir.path(), "mesh").unwrap();
        let mut snapshot = two_cubes();
        for k in 0..11 {
            snapshot.time = 0.01 * k as f64;
            let path = series.write(&snapshot).unwrap();
            assert_eq!(
                path.file_name().unwrap().to_str().unwrap(),
                format!("mesh_000{k:02}.vtu")
            );
        }
        assert_eq!(series.entries()[10].1, "mesh_00010.vtu");
        // A time that does not increase is refused, and nothing is listed for it.
        let err = series.write(&snapshot).unwrap_err();
        assert!(matches!(err, MeshError::Invalid(_)), "{err}");
        assert_eq!(pvd_entries(&series.pvd_path()).len(), 11);
    }

    #[test]
    fn an_unwritable_folder_is_an_error_naming_its_path() {
        // A regular file where the folder should be: no folder can be made there
        // (as root too, unlike a read-only folder).
        let dir = tempfile::tempdir().unwrap();
        let blocker = dir.path().join("results");
        std::fs::write(&blocker, b"not a folder").unwrap();
        let target = blocker.join("mesh");
        let err = MeshSeries::new(&target, "arm").unwrap_err();
        assert!(matches!(&err, MeshError::Io { path, .. } if *path == target));
        assert!(
            err.to_string().contains(&target.display().to_string()),
            "{err}"
        );
        // Writing a snapshot into a folder that has gone names the file.
        let mut series = MeshSeries::new(dir.path().join("gone"), "arm").unwrap();
        std::fs::remove_dir(series.dir()).unwrap();
        let err = series.write(&two_cubes()).unwrap_err();
        let file = dir.path().join("gone/arm_00000.vtu");
        assert!(
            err.to_string().contains(&file.display().to_string()),
            "{err}"
        );
        assert!(series.entries().is_empty());
    }

    #[test]
    fn inconsistent_snapshots_are_refused_before_anything_is_written() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.vtu");
        let mut short = two_cubes();
        short.von_mises.pop();
        let mut outside = two_cubes();
        outside.lines[0][1] = 12;
        for (snapshot, needle) in [(short, "von_mises has 1"), (outside, "point 12")] {
            let err = write_vtu(&path, &snapshot).unwrap_err();
            assert!(err.to_string().contains(needle), "{err}");
        }
        assert!(!path.exists());
    }

    #[test]
    fn a_snapshot_from_the_simulation_renumbers_the_nodes_and_reads_the_solids() {
        // Two cubes of a block stretching along x, after one step; the snapshot takes
        // the model nodes in reverse order, so model node k is point 11 − k.
        let model = stretching_block([2, 1, 1], 10.0);
        let mut sim = Simulation::new(&model).unwrap();
        sim.step().unwrap();
        let nodes: Vec<usize> = (0..12).rev().collect();
        let snapshot = MeshSnapshot::from_simulation(&mut sim, &nodes, 0..2, &[]).unwrap();
        assert_eq!(snapshot.time, sim.time());
        for (i, &k) in nodes.iter().enumerate() {
            let x = sim.node_position(k).unwrap();
            assert_eq!(snapshot.points[i], <[f64; 3]>::from(x));
            let u = x - model.nodes[k].position;
            assert_eq!(snapshot.displacement[i], <[f64; 3]>::from(u));
            assert_eq!(
                snapshot.velocity[i],
                <[f64; 3]>::from(sim.node_velocity(k).unwrap())
            );
        }
        for (e, hex) in snapshot.hexes.iter().enumerate() {
            let Element::Hex8 {
                nodes: model_hex, ..
            } = &model.elements[e]
            else {
                unreachable!()
            };
            assert_eq!(*hex, model_hex.map(|k| 11 - k));
            let state = sim.solid_state(e).unwrap();
            assert_eq!(snapshot.von_mises[e], state.von_mises);
            assert!(state.von_mises > 0.0);
            assert_eq!(
                snapshot.strain_energy_density[e],
                state.strain_energy_density
            );
            assert_eq!(snapshot.volume_ratio[e], state.volume_ratio);
        }
        assert!(snapshot.lines.is_empty());
        // "tissue" is part 1 of the model.
        assert_eq!(snapshot.cell_part, [1, 1]);
        assert_eq!(snapshot.cell_element, [0, 1]);
        snapshot.validate().unwrap();

        // A node missing from the list, an element that is not a hex8.
        let err = MeshSnapshot::from_simulation(&mut sim, &nodes[1..], 0..2, &[]).unwrap_err();
        assert!(err.to_string().contains("uses node 11"), "{err}");
        let err = MeshSnapshot::from_simulation(&mut sim, &nodes, 0..3, &[]).unwrap_err();
        assert!(err.to_string().contains("elements[2]"), "{err}");
        let err = MeshSnapshot::from_simulation(&mut sim, &nodes, 0..2, &[1]).unwrap_err();
        assert!(
            err.to_string()
                .contains("elements[1] is not a muscle or a beam"),
            "{err}"
        );
    }

    #[test]
    fn muscles_and_bone_beams_are_drawn_as_lines_of_their_own_points() {
        // The deformable arm: every muscle's path and every bone beam as polylines.
        // Independent of the drawing code: a muscle's segments add up to the length
        // its force law used (`Muscle::length`, computed by the force code from the
        // same path), its first and last points are its origin and insertion nodes,
        // and at t = 0 nothing has moved; a beam's ends are where the model put them.
        use crate::arm::fe_model::{self, FeArmOptions, LowerArmModel};
        let arm = crate::arm::ArmModel::bundled().unwrap();
        let fe = fe_model::build(
            &arm,
            &FeArmOptions {
                lower_arm: LowerArmModel::Deformable(Box::default()),
                ..FeArmOptions::default()
            },
        )
        .unwrap();
        let d = fe.deformable.as_ref().unwrap();
        let mut lines = fe.muscle_elements.clone();
        lines.extend(d.beam_elements.clone());
        let nodes: Vec<usize> = d.tissue_nodes.clone().collect();
        let mut sim = Simulation::new(&fe.model).unwrap();
        let at_rest =
            MeshSnapshot::from_simulation(&mut sim, &nodes, d.tissue_elements.clone(), &lines)
                .unwrap();
        assert!(at_rest
            .displacement
            .iter()
            .flatten()
            .all(|u| u.abs() < 1e-15));
        for _ in 0..20 {
            sim.step().unwrap();
        }
        let snap =
            MeshSnapshot::from_simulation(&mut sim, &nodes, d.tissue_elements.clone(), &lines)
                .unwrap();
        snap.validate().unwrap();
        let hexes = d.tissue_elements.len();
        assert_eq!(snap.hexes.len(), hexes);
        let cells_of = |e: usize| -> Vec<usize> {
            (0..snap.lines.len())
                .filter(|&l| snap.cell_element[hexes + l] == e as i32)
                .collect()
        };
        let p = |i: usize| Vector3::from(snap.points[i]);
        for &e in &fe.muscle_elements {
            let cells = cells_of(e);
            let Element::Muscle {
                origin,
                insertion,
                via,
                ..
            } = &fe.model.elements[e]
            else {
                unreachable!()
            };
            assert_eq!(cells.len(), via.len() + 1, "muscle {e}");
            let length: f64 = cells
                .iter()
                .map(|&l| (p(snap.lines[l][1]) - p(snap.lines[l][0])).norm())
                .sum();
            let m = sim.muscle(e).unwrap();
            assert!(
                (length - m.length).abs() < 1e-12 * m.length,
                "{length} vs {}",
                m.length
            );
            assert_eq!(
                p(snap.lines[cells[0]][0]),
                sim.node_position(*origin).unwrap()
            );
            let last = snap.lines[*cells.last().unwrap()][1];
            assert_eq!(p(last), sim.node_position(*insertion).unwrap());
            assert_eq!(snap.axial_force[cells[0]], sim.element_force(e).unwrap());
        }
        for e in d.beam_elements.clone() {
            let cells = cells_of(e);
            assert_eq!(cells.len(), 1, "beam {e}");
            let Element::Beam { ends, part, .. } = &fe.model.elements[e] else {
                unreachable!()
            };
            let [a, b] = at_rest.lines[cells[0]];
            assert!((Vector3::from(at_rest.points[a]) - ends[0]).norm() < 1e-15);
            assert!((Vector3::from(at_rest.points[b]) - ends[1]).norm() < 1e-15);
            assert_eq!(
                snap.cell_part[hexes + cells[0]],
                part_index(&sim, part.as_deref())
            );
            assert!(snap.cell_part[hexes + cells[0]] >= 0);
        }
    }
}
