//! Penalty contact (docs/fe-engine.md §12): secondary nodes against the faceted
//! main surface, one way or both ways (surface to surface).
//!
//! - `surface.rs`: surfaces at run time (facets, normals checked, node areas,
//!   segment stiffness);
//! - `geometry.rs`: a node's closest point on a facet;
//! - `search.rs`: bucket search of the facets near each node;
//! - this file: a contact at run time (its passes, stiffness per node, bounds) and
//!   what it reports.
//!
//! The forces themselves are `forces/contact.rs`.

pub(crate) mod geometry;
pub(crate) mod search;
pub(crate) mod surface;

use nalgebra::Vector3;

use crate::fe::error::SimError;
use crate::fe::model::{Contact, Model, Penalty};
use geometry::Projection;
use search::Buckets;
use surface::SurfaceSet;

type V3 = Vector3<f64>;

/// Default sliding speed below which Coulomb friction is regularised [m/s].
pub const DEFAULT_FRICTION_VELOCITY: f64 = 1e-3;

/// One direction of a contact: these nodes against that surface's facets.
#[derive(Clone, Debug)]
pub(crate) struct Pass {
    /// The secondary nodes, ascending.
    pub nodes: Vec<usize>,
    /// Per secondary node, its own stiffness [N/m]: the layer's E A/h, the fixed
    /// value, or (segment rule) the scaled smallest segment stiffness of its own
    /// faces; None where the rule leaves it to the facet.
    pub node_stiffness: Vec<Option<f64>>,
    /// Index of the main surface.
    pub main: usize,
    pub buckets: Buckets,
    /// Per secondary node, its pair at the last evaluation (None: nothing near).
    pub hits: Vec<Option<Hit>>,
    /// Per main facet, its centroid and the radius of the sphere about it that
    /// holds its corners, at the last evaluation (to skip far facets cheaply).
    pub spheres: Vec<(V3, f64)>,
    /// The main surface's node positions when the buckets were last built (empty:
    /// never built).
    pub built_at: Vec<V3>,
}

/// A secondary node against its nearest facet, at one evaluation.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Hit {
    pub node: usize,
    pub facet: usize,
    pub projection: Projection,
    /// The unit direction the contact pushes the node along: from the closest
    /// point to the node, on the facet's outer side (the facet's normal over it).
    pub normal: V3,
    /// The free rigid bodies the pair acts on and their part of gᵀM⁻¹g (body
    /// `usize::MAX`: none).
    pub on_bodies: [(usize, f64); 2],
    /// Penetration into the contact surface [m] (≤ 0: not touching).
    pub penetration: f64,
    pub stiffness: f64,
    /// The pair's stable step (before the safety factor) [s].
    pub dt: f64,
    /// The forces on the node: the penalty (`Contact`), and damping plus friction
    /// (`Damping`) [N]; zero when not touching.
    pub elastic: V3,
    pub viscous: V3,
    /// |friction force| [N].
    pub friction: f64,
}

/// What a contact carries at the last force evaluation (both passes together).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactReport {
    /// Σ of the normal force magnitudes [N] (penalty + damping).
    pub normal_force: f64,
    /// The resultant force on the first side (`nodes` / `nodes_of`) [N].
    pub force: V3,
    /// Σ of the friction force magnitudes [N].
    pub friction_force: f64,
    /// Node–facet pairs in contact.
    pub active: usize,
    /// The deepest penetration [m] (0 with none).
    pub max_penetration: f64,
    /// The penalty springs' elastic energy Σ ½ k p² [J].
    pub energy: f64,
}

/// A contact at run time.
#[derive(Clone, Debug)]
pub(crate) struct ContactState {
    pub name: String,
    pub passes: Vec<Pass>,
    /// The segment rule's scale factor (it multiplies the facets' K A²/V); None for
    /// the other rules.
    pub segment_scale: Option<f64>,
    pub thickness: f64,
    /// The deepest penetration tolerated [m].
    pub bound: f64,
    pub friction: f64,
    pub friction_velocity: f64,
    pub damping_ratio: f64,
    pub report: ContactReport,
}

impl ContactState {
    /// How far from the facets a node is looked for: outside, the thickness and
    /// half the bound again (a node about to touch bounds the step already);
    /// inside, twice the bound into the contact surface, so that a node that went
    /// past the bound within one step is still seen (and stops the run) rather
    /// than lost.
    pub(crate) fn reach(&self) -> f64 {
        (self.thickness + 0.5 * self.bound).max(2.0 * self.bound - self.thickness)
    }
}

fn surface_index(model: &Model, path: &str, name: &str) -> Result<usize, SimError> {
    model
        .surfaces
        .iter()
        .position(|s| s.name == name)
        .ok_or_else(|| SimError::invalid(path, format!("surface \"{name}\" is not in surfaces")))
}

fn finite_non_negative(path: String, v: f64) -> Result<(), SimError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(SimError::invalid(
            path,
            format!("{v} must be finite and >= 0"),
        ))
    }
}

/// Builds contact `c` of the model on the run-time surfaces.
pub(crate) fn build_contact(
    model: &Model,
    c: usize,
    def: &Contact,
    surfaces: &[SurfaceSet],
) -> Result<ContactState, SimError> {
    let path = format!("contacts[{c}]");
    let main = surface_index(model, &format!("{path}.surface"), &def.surface)?;
    finite_non_negative(format!("{path}.thickness"), def.thickness)?;
    finite_non_negative(format!("{path}.friction"), def.friction)?;
    finite_non_negative(format!("{path}.damping_ratio"), def.damping_ratio)?;
    let friction_velocity = def.friction_velocity.unwrap_or(DEFAULT_FRICTION_VELOCITY);
    if !(friction_velocity.is_finite() && friction_velocity > 0.0) {
        return Err(SimError::invalid(
            format!("{path}.friction_velocity"),
            format!("{friction_velocity} must be positive"),
        ));
    }
    // The secondary side: a node list or a surface's nodes.
    let first: Result<(Vec<usize>, Option<usize>), SimError> = match (&def.nodes, &def.nodes_of) {
        (Some(list), None) => {
            if list.is_empty() {
                return Err(SimError::invalid(format!("{path}.nodes"), "no nodes"));
            }
            for (i, &n) in list.iter().enumerate() {
                if n >= model.nodes.len() {
                    return Err(SimError::invalid(
                        format!("{path}.nodes[{i}]"),
                        format!(
                            "node {n} does not exist (the deck has {} nodes)",
                            model.nodes.len()
                        ),
                    ));
                }
            }
            let mut nodes = list.clone();
            nodes.sort_unstable();
            nodes.dedup();
            Ok((nodes, None))
        }
        (None, Some(name)) => {
            let s = surface_index(model, &format!("{path}.nodes_of"), name)?;
            Ok((surfaces[s].nodes.clone(), Some(s)))
        }
        _ => Err(SimError::invalid(
            path.clone(),
            "give exactly one of nodes (a list) and nodes_of (a surface's name)",
        )),
    };
    let (nodes, first_surface) = first?;
    if def.two_way && first_surface.is_none() {
        return Err(SimError::invalid(
            format!("{path}.two_way"),
            "a two-way contact needs nodes_of (the surface that the main surface's nodes must not enter)",
        ));
    }
    if first_surface == Some(main) {
        return Err(SimError::invalid(
            format!("{path}.nodes_of"),
            "the same surface on both sides (self-contact is not supported)",
        ));
    }
    let segment_scale = match def.penalty {
        Penalty::Segment { scale } => {
            if !(scale.is_finite() && scale > 0.0) {
                return Err(SimError::invalid(
                    format!("{path}.penalty.segment.scale"),
                    format!("{scale} must be positive"),
                ));
            }
            Some(scale)
        }
        Penalty::Layer { young, thickness } => {
            for (field, v) in [("young", young), ("thickness", thickness)] {
                if !(v.is_finite() && v > 0.0) {
                    return Err(SimError::invalid(
                        format!("{path}.penalty.layer.{field}"),
                        format!("{v} must be positive"),
                    ));
                }
            }
            None
        }
        Penalty::Stiffness(k) => {
            if !(k.is_finite() && k > 0.0) {
                return Err(SimError::invalid(
                    format!("{path}.penalty.stiffness"),
                    format!("{k} must be positive"),
                ));
            }
            None
        }
    };
    let mut passes = vec![pass(&path, def, nodes, first_surface, main, surfaces)?];
    if def.two_way {
        let s = first_surface.expect("checked above");
        passes.push(pass(
            &path,
            def,
            surfaces[main].nodes.clone(),
            Some(main),
            s,
            surfaces,
        )?);
    }
    let bound = match def.max_penetration {
        Some(b) => {
            if !(b.is_finite() && b > 0.0) {
                return Err(SimError::invalid(
                    format!("{path}.max_penetration"),
                    format!("{b} must be positive"),
                ));
            }
            b
        }
        None if def.thickness > 0.0 => def.thickness,
        // A quarter of the shortest facet edge on either side: deeper than that, a
        // node is as near another facet as its own, and the contact has lost it.
        None => {
            let main_edge = surfaces[main].shortest_edge;
            let own_edge = first_surface.map_or(f64::INFINITY, |s| surfaces[s].shortest_edge);
            0.25 * main_edge.min(own_edge)
        }
    };
    Ok(ContactState {
        name: if def.name.is_empty() {
            format!("contacts[{c}]")
        } else {
            def.name.clone()
        },
        passes,
        segment_scale,
        thickness: def.thickness,
        bound,
        friction: def.friction,
        friction_velocity,
        damping_ratio: def.damping_ratio,
        report: ContactReport::default(),
    })
}

/// One pass: `nodes` (of surface `own`, if they are a surface's) against `main`,
/// with each node's own stiffness under the contact's rule.
fn pass(
    path: &str,
    def: &Contact,
    nodes: Vec<usize>,
    own: Option<usize>,
    main: usize,
    surfaces: &[SurfaceSet],
) -> Result<Pass, SimError> {
    let own_index = |n: usize| {
        own.and_then(|s| {
            let s = &surfaces[s];
            s.nodes.binary_search(&n).ok().map(|i| (s, i))
        })
    };
    let mut node_stiffness = Vec::with_capacity(nodes.len());
    for &n in &nodes {
        let k = match def.penalty {
            Penalty::Stiffness(k) => Some(k),
            Penalty::Layer { young, thickness } => {
                let Some((s, i)) = own_index(n) else {
                    return Err(SimError::invalid(
                        format!("{path}.penalty.layer"),
                        "the layer rule needs each node's area: give the nodes as nodes_of (a surface)",
                    ));
                };
                Some(young * s.node_area[i] / thickness)
            }
            Penalty::Segment { scale } => own_index(n)
                .and_then(|(s, i)| s.node_segment_stiffness[i])
                .map(|k| scale * k),
        };
        node_stiffness.push(k);
    }
    if matches!(def.penalty, Penalty::Segment { .. }) {
        // Each pair needs a value from one side at least.
        let facet = surfaces[main]
            .facets
            .iter()
            .position(|f| f.segment_stiffness.is_none());
        let node = node_stiffness.iter().position(|k| k.is_none());
        if let (Some(f), Some(i)) = (facet, node) {
            return Err(SimError::invalid(
                format!("{path}.penalty"),
                format!(
                    "the segment rule takes K A²/V from a solid behind a facet, but facet {f} of surface \"{}\" and node {} have none (a rigid or shell-less side): use layer or stiffness",
                    surfaces[main].name, nodes[i]
                ),
            ));
        }
    }
    Ok(Pass {
        hits: vec![None; nodes.len()],
        spheres: Vec::new(),
        built_at: Vec::new(),
        nodes,
        node_stiffness,
        main,
        buckets: Buckets::default(),
    })
}
