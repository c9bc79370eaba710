//! Surfaces at run time: their facets (explicit ones and the exterior faces of the
//! hexahedra of named parts), the check that their normals agree, each node's
//! share of the area, and the segment stiffness K A²/V of the solid behind each
//! facet where there is one.

use std::collections::{BTreeMap, HashMap};

use nalgebra::Vector3;

use crate::fe::contact::geometry::facet_area;
use crate::fe::elements::hex8::{Hex8, FACES};
use crate::fe::error::SimError;
use crate::fe::materials::{NeoHookean, OgdenProny};
use crate::fe::model::{Element, Material, Model, Surface};

type V3 = Vector3<f64>;

/// One facet: 3 or 4 corner nodes counter-clockwise seen from its outside.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Facet {
    pub nodes: [usize; 4],
    pub corners: usize,
    /// K A²/V of the hexahedron this facet is a face of (before the penalty's
    /// scale factor), if it is one.
    pub segment_stiffness: Option<f64>,
    /// Bit c set: the edge from corner c to c + 1 is the surface's boundary (no
    /// other facet has it). A node whose nearest point is on such an edge is beside
    /// the surface, not in it.
    pub free_edges: u8,
}

impl Facet {
    pub(crate) fn nodes(&self) -> &[usize] {
        &self.nodes[..self.corners]
    }
}

/// A surface at run time.
#[derive(Clone, Debug)]
pub(crate) struct SurfaceSet {
    pub name: String,
    pub facets: Vec<Facet>,
    /// Its distinct nodes, ascending.
    pub nodes: Vec<usize>,
    /// Per entry of `nodes`: its share of the surface's area (a facet's area split
    /// equally among its corners) [m²], initial configuration.
    pub node_area: Vec<f64>,
    /// Per entry of `nodes`: the smallest segment stiffness of its facets with a
    /// solid behind them, if any.
    pub node_segment_stiffness: Vec<Option<f64>>,
    /// The shortest facet edge [m], initial configuration.
    pub shortest_edge: f64,
}

/// The bulk modulus of a solid material [Pa].
fn bulk_modulus(material: &Material) -> Option<f64> {
    match material {
        Material::NeoHookean {
            density,
            young,
            poisson,
            ..
        } => {
            let law = NeoHookean {
                density: *density,
                young: *young,
                poisson: *poisson,
            };
            let (lambda, mu) = law.lame();
            Some(lambda + 2.0 * mu / 3.0)
        }
        Material::OgdenProny {
            density,
            ogden,
            poisson,
            prony,
            ..
        } => Some(
            OgdenProny {
                density: *density,
                ogden: ogden.clone(),
                poisson: *poisson,
                prony: prony.clone(),
            }
            .bulk_modulus(),
        ),
        Material::Muscle(_) => None,
    }
}

/// A face's nodes, sorted: the key under which two elements share it.
fn face_key(nodes: &[usize]) -> Vec<usize> {
    let mut k = nodes.to_vec();
    k.sort_unstable();
    k
}

/// The faces of every hexahedron, by key: (element, oriented face nodes).
fn hex_faces(model: &Model) -> HashMap<Vec<usize>, Vec<(usize, [usize; 4])>> {
    let mut faces: HashMap<Vec<usize>, Vec<(usize, [usize; 4])>> = HashMap::new();
    for (e, el) in model.elements.iter().enumerate() {
        if let Element::Hex8 { nodes, .. } = el {
            for f in FACES {
                let face = f.map(|i| nodes[i]);
                faces.entry(face_key(&face)).or_default().push((e, face));
            }
        }
    }
    faces
}

/// K A²/V of face `face` of hexahedron `element`.
fn segment_stiffness(model: &Model, x: &[V3], element: usize, face: &[usize]) -> Option<f64> {
    let Element::Hex8 {
        nodes, material, ..
    } = &model.elements[element]
    else {
        return None;
    };
    let k = bulk_modulus(model.materials.get(material)?)?;
    let volume = Hex8::new(&nodes.map(|n| x[n])).ok()?.volume();
    let corners: Vec<V3> = face.iter().map(|&n| x[n]).collect();
    let area = facet_area(&corners);
    Some(k * area * area / volume)
}

/// Builds every surface of the model, checking its facets.
pub(crate) fn build_surfaces(model: &Model, x: &[V3]) -> Result<Vec<SurfaceSet>, SimError> {
    let faces = hex_faces(model);
    let mut out = Vec::with_capacity(model.surfaces.len());
    for (s, def) in model.surfaces.iter().enumerate() {
        out.push(build_surface(model, x, &faces, s, def)?);
    }
    Ok(out)
}

fn build_surface(
    model: &Model,
    x: &[V3],
    faces: &HashMap<Vec<usize>, Vec<(usize, [usize; 4])>>,
    s: usize,
    def: &Surface,
) -> Result<SurfaceSet, SimError> {
    let path = format!("surfaces[{s}]");
    // Where each facet came from, for messages.
    let mut facets: Vec<(Facet, String)> = Vec::new();
    for (j, f) in def.facets.iter().enumerate() {
        let p = format!("{path}.facets[{j}]");
        if !(f.len() == 3 || f.len() == 4) {
            return Err(SimError::invalid(
                p,
                format!("a facet has 3 or 4 nodes, not {}", f.len()),
            ));
        }
        for (c, &n) in f.iter().enumerate() {
            if n >= x.len() {
                return Err(SimError::invalid(
                    format!("{p}[{c}]"),
                    format!("node {n} does not exist (the deck has {} nodes)", x.len()),
                ));
            }
        }
        let mut nodes = [f[0]; 4];
        nodes[..f.len()].copy_from_slice(f);
        // A quadrilateral that is a face of a hexahedron has its solid behind it.
        let solid = faces
            .get(&face_key(f))
            .and_then(|list| list.first())
            .and_then(|&(e, _)| segment_stiffness(model, x, e, f));
        facets.push((
            Facet {
                nodes,
                corners: f.len(),
                segment_stiffness: solid,
                free_edges: 0,
            },
            p,
        ));
    }
    // The exterior of the listed parts' hexahedra together: the faces no other of
    // them shares (a face between two listed parts is inside the surface).
    for (j, part) in def.parts.iter().enumerate() {
        if !model.parts.contains(part) {
            return Err(SimError::invalid(
                format!("{path}.parts[{j}]"),
                format!("part \"{part}\" is not in parts"),
            ));
        }
        let has_hexes = model
            .elements
            .iter()
            .any(|el| matches!(el, Element::Hex8 { part: Some(p), .. } if p == part));
        if !has_hexes {
            return Err(SimError::invalid(
                format!("{path}.parts[{j}]"),
                format!("part \"{part}\" has no hex8 elements"),
            ));
        }
    }
    if !def.parts.is_empty() {
        let mut count: BTreeMap<Vec<usize>, (usize, usize, [usize; 4])> = BTreeMap::new();
        for (e, el) in model.elements.iter().enumerate() {
            if let Element::Hex8 {
                nodes,
                part: Some(p),
                ..
            } = el
            {
                if !def.parts.contains(p) {
                    continue;
                }
                for f in FACES {
                    let face = f.map(|i| nodes[i]);
                    count
                        .entry(face_key(&face))
                        .and_modify(|c| c.0 += 1)
                        .or_insert((1, e, face));
                }
            }
        }
        // In element order (the map is keyed by nodes): deterministic and local.
        let mut exterior: Vec<(usize, [usize; 4])> = count
            .into_values()
            .filter(|c| c.0 == 1)
            .map(|c| (c.1, c.2))
            .collect();
        exterior.sort_unstable();
        let parts = def.parts.join(", ");
        for (e, face) in exterior {
            facets.push((
                Facet {
                    nodes: face,
                    corners: 4,
                    segment_stiffness: segment_stiffness(model, x, e, &face),
                    free_edges: 0,
                },
                format!("{path} (parts {parts}): the exterior face {face:?} of elements[{e}]"),
            ));
        }
    }
    if facets.is_empty() {
        return Err(SimError::invalid(
            path,
            format!("surface \"{}\" has no facets", def.name),
        ));
    }
    check_facets(&facets, x)?;
    // Boundary edges: those of one facet only.
    let mut uses: HashMap<(usize, usize), usize> = HashMap::new();
    let undirected = |a: usize, b: usize| (a.min(b), a.max(b));
    for (f, _) in &facets {
        let n = f.nodes();
        for c in 0..f.corners {
            *uses
                .entry(undirected(n[c], n[(c + 1) % f.corners]))
                .or_default() += 1;
        }
    }
    for (f, _) in facets.iter_mut() {
        let n = f.nodes;
        for c in 0..f.corners {
            if uses[&undirected(n[c], n[(c + 1) % f.corners])] == 1 {
                f.free_edges |= 1 << c;
            }
        }
    }
    let mut all_nodes: Vec<usize> = facets
        .iter()
        .flat_map(|(f, _)| f.nodes().to_vec())
        .collect();
    all_nodes.sort_unstable();
    all_nodes.dedup();
    let index = |n: usize| all_nodes.binary_search(&n).expect("a facet node");
    let mut node_area = vec![0.0; all_nodes.len()];
    let mut node_segment_stiffness: Vec<Option<f64>> = vec![None; all_nodes.len()];
    let mut shortest_edge = f64::INFINITY;
    for (f, _) in &facets {
        let corners: Vec<V3> = f.nodes().iter().map(|&n| x[n]).collect();
        let share = facet_area(&corners) / f.corners as f64;
        for (c, &n) in f.nodes().iter().enumerate() {
            let i = index(n);
            node_area[i] += share;
            if let Some(k) = f.segment_stiffness {
                node_segment_stiffness[i] = Some(node_segment_stiffness[i].map_or(k, |m| m.min(k)));
            }
            let edge = (corners[(c + 1) % f.corners] - corners[c]).norm();
            shortest_edge = shortest_edge.min(edge);
        }
    }
    Ok(SurfaceSet {
        name: def.name.clone(),
        facets: facets.into_iter().map(|(f, _)| f).collect(),
        nodes: all_nodes,
        node_area,
        node_segment_stiffness,
        shortest_edge,
    })
}

/// Repeated corners, zero area and disagreeing normals: two facets that share an
/// edge must run along it in opposite directions, or one of them faces the other way.
fn check_facets(facets: &[(Facet, String)], x: &[V3]) -> Result<(), SimError> {
    let mut directed: HashMap<(usize, usize), usize> = HashMap::new();
    for (j, (f, label)) in facets.iter().enumerate() {
        let nodes = f.nodes();
        if face_key(nodes).windows(2).any(|w| w[0] == w[1]) {
            return Err(SimError::invalid(
                label.clone(),
                format!("the facet {nodes:?} repeats a node"),
            ));
        }
        let corners: Vec<V3> = nodes.iter().map(|&n| x[n]).collect();
        let area = facet_area(&corners);
        if area.is_nan() || area <= 0.0 {
            return Err(SimError::invalid(
                label.clone(),
                format!("the facet {nodes:?} has no area"),
            ));
        }
        for c in 0..f.corners {
            let edge = (nodes[c], nodes[(c + 1) % f.corners]);
            if let Some(&other) = directed.get(&edge) {
                return Err(SimError::invalid(
                    label.clone(),
                    format!(
                        "its normal disagrees with that of {}: both run along the edge {}–{} in the same direction (reverse one facet's nodes)",
                        facets[other].1, edge.0, edge.1
                    ),
                ));
            }
            directed.insert(edge, j);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::mesh::block;
    use crate::fe::model::Node;

    fn cube_model(divisions: [usize; 3]) -> Model {
        let (x, hexes) = block(V3::zeros(), V3::new(1.0, 1.0, 1.0), divisions);
        Model {
            nodes: x.iter().map(|p| Node::at(p.x, p.y, p.z)).collect(),
            parts: vec!["cube".into()],
            materials: [(
                "m".to_string(),
                Material::NeoHookean {
                    density: 1000.0,
                    young: 3e6,
                    poisson: 0.25,
                    hourglass: None,
                },
            )]
            .into(),
            elements: hexes
                .into_iter()
                .map(|nodes| Element::Hex8 {
                    nodes,
                    material: "m".into(),
                    part: Some("cube".into()),
                })
                .collect(),
            ..Model::default()
        }
    }

    #[test]
    fn a_part_s_surface_is_its_exterior_faces_facing_out() {
        // A 2×2×2 block of unit size: 6 sides × 4 faces = 24 exterior faces, 26
        // surface nodes (27 less the centre), area 6, each normal pointing away
        // from the centre (½, ½, ½). K = E/(3(1 − 2ν)) = 3e6/1.5 = 2e6 Pa, each
        // face A = ¼ on an element of V = ⅛: K A²/V = 2e6 · (1/16)/(1/8) = 1e6 N/m.
        let mut model = cube_model([2, 2, 2]);
        model.surfaces = vec![Surface {
            name: "skin".into(),
            parts: vec!["cube".into()],
            ..Surface::default()
        }];
        let x: Vec<V3> = model.nodes.iter().map(|n| n.position).collect();
        let s = &build_surfaces(&model, &x).unwrap()[0];
        assert_eq!(s.facets.len(), 24);
        assert_eq!(s.nodes.len(), 26);
        assert!((s.node_area.iter().sum::<f64>() - 6.0).abs() < 1e-12);
        for f in &s.facets {
            let c: Vec<V3> = f.nodes().iter().map(|&n| x[n]).collect();
            let m = c.iter().sum::<V3>() / 4.0;
            let n = (c[1] - c[0]).cross(&(c[2] - c[0]));
            assert!(n.dot(&(m - V3::repeat(0.5))) > 0.0, "{:?}", f.nodes);
            assert!((f.segment_stiffness.unwrap() - 1e6).abs() < 1e-3);
        }
        assert!((s.shortest_edge - 0.5).abs() < 1e-15);
    }

    #[test]
    fn facets_that_disagree_or_degenerate_are_named() {
        // Two triangles on the bottom square 0-1-2-3: (0, 1, 2) runs 2→0 and
        // (0, 2, 3) runs 0→2: they agree. (0, 3, 2) runs 2→0 like the first: its
        // normal points the other way.
        let mut model = cube_model([1, 1, 1]);
        let surface = |facets: Vec<Vec<usize>>| Surface {
            name: "s".into(),
            facets,
            ..Surface::default()
        };
        let x: Vec<V3> = model.nodes.iter().map(|n| n.position).collect();
        model.surfaces = vec![surface(vec![vec![0, 1, 2], vec![0, 2, 3]])];
        assert!(build_surfaces(&model, &x).is_ok());
        model.surfaces = vec![surface(vec![vec![0, 1, 2], vec![0, 3, 2]])];
        let err = build_surfaces(&model, &x).unwrap_err().to_string();
        assert!(
            err.contains("surfaces[0].facets[1]") && err.contains("disagrees"),
            "{err}"
        );
        assert!(err.contains("surfaces[0].facets[0]"), "{err}");
        model.surfaces = vec![surface(vec![vec![0, 1, 1]])];
        let err = build_surfaces(&model, &x).unwrap_err().to_string();
        assert!(err.contains("repeats a node"), "{err}");
        // Node 3 moved onto the line through nodes 0 and 1: a facet without area.
        let mut line = x.clone();
        line[3] = V3::new(2.0, 0.0, 0.0);
        model.surfaces = vec![surface(vec![vec![0, 1, 3]])];
        let err = build_surfaces(&model, &line).unwrap_err().to_string();
        assert!(err.contains("no area"), "{err}");
        model.surfaces = vec![surface(vec![vec![0, 1]])];
        let err = build_surfaces(&model, &x).unwrap_err().to_string();
        assert!(err.contains("3 or 4 nodes"), "{err}");
        model.surfaces = vec![Surface {
            name: "s".into(),
            parts: vec!["bone".into()],
            ..Surface::default()
        }];
        let err = build_surfaces(&model, &x).unwrap_err().to_string();
        assert!(
            err.contains("surfaces[0].parts[0]") && err.contains("bone"),
            "{err}"
        );
    }
}
