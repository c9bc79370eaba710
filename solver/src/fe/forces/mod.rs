//! Phase 1 of the step: the forces at x_n (rates from v_{n−½}), one file per kind
//! of force term, all adding into one [`Forces`] accumulator.
//!
//! Each force is stored per energy category (internal, damping, hourglass,
//! external) so that `energy.rs` can account the work of each, and either on a
//! node or directly on a rigid body as a wrench about its centre (via points fixed
//! to a body, joint forces, body loads). Elements also report their stable step
//! (`step/time_step.rs`) while their forces are evaluated, since both need the
//! same state.
//!
//! - `solid.rs`: hexahedra (internal, hourglass and bulk-viscosity forces; the
//!   viscous state of hyper-viscoelastic materials);
//! - `muscle.rs`: Hill-type muscles along their polyline paths;
//! - `discrete.rs`: springs and dampers between two nodes;
//! - `beam.rs`: beams between two rigid bodies (forces and moments on the bodies);
//! - `joint.rs`: penalty pairs and joint springs/dampers on the bodies;
//! - `contact.rs`: penalty contact of nodes against faceted surfaces;
//! - `external.rs`: gravity, nodal and body loads.

pub(crate) mod beam;
pub(crate) mod contact;
pub(crate) mod discrete;
pub(crate) mod external;
pub(crate) mod joint;
pub(crate) mod muscle;
pub(crate) mod solid;

use nalgebra::Vector3;
use rayon::prelude::*;

use crate::fe::assembly::Nodes;
use crate::fe::elements::muscle::PathPoint;
use crate::fe::energy::{Category, CATEGORIES};
use crate::fe::rigid::{Body, Wrench};
use crate::fe::step::update::{NODE_CHUNK, PARALLEL_MIN_NODES};

type V3 = Vector3<f64>;

/// A point an element acts on: a node (free or slaved) or a point fixed to a body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PointRef {
    Node(usize),
    /// Body index and body-frame offset from its centre of mass.
    Body(usize, V3),
}

impl PointRef {
    /// Position and velocity of the point at the current state.
    pub(crate) fn state(self, nodes: &Nodes, bodies: &[Body]) -> PathPoint {
        match self {
            PointRef::Node(k) => PathPoint {
                position: nodes.x[k],
                velocity: nodes.v[k],
            },
            PointRef::Body(b, offset) => {
                let x = bodies[b].point(&offset);
                PathPoint {
                    position: x,
                    velocity: bodies[b].point_velocity(&x),
                }
            }
        }
    }
}

/// The state the forces are evaluated at: t_n, the nodes (x_n, v_{n−½}) and the bodies.
#[derive(Clone, Copy, Debug)]
pub(crate) struct State<'a> {
    pub time: f64,
    pub nodes: &'a Nodes,
    pub bodies: &'a [Body],
}

/// Per-category forces on nodes and directly on bodies (about their centres).
#[derive(Clone, Debug)]
pub(crate) struct Forces {
    pub nodal: [Vec<V3>; CATEGORIES],
    pub body: Vec<[Wrench; CATEGORIES]>,
    /// Energy [J] the solids' viscous materials dissipated over the step that led to
    /// this state: part of the internal forces' work that is not stored; the energy
    /// account moves it from internal to damping (`Energy::dissipate`).
    pub solid_dissipation: f64,
}

impl Forces {
    /// All zero, for `nodes` nodes and `bodies` bodies.
    pub(crate) fn new(nodes: usize, bodies: usize) -> Forces {
        Forces {
            nodal: std::array::from_fn(|_| vec![V3::zeros(); nodes]),
            body: vec![[Wrench::default(); CATEGORIES]; bodies],
            solid_dissipation: 0.0,
        }
    }
    pub(crate) fn clear(&mut self) {
        // In parallel for a big mesh (a serial section of every step otherwise:
        // five categories of 24 bytes per node), in one parallel loop.
        if self.nodal[0].len() >= PARALLEL_MIN_NODES {
            self.nodal
                .par_iter_mut()
                .flat_map(|c| c.par_chunks_mut(NODE_CHUNK))
                .for_each(|c| c.fill(V3::zeros()));
        } else {
            self.nodal.iter_mut().for_each(|c| c.fill(V3::zeros()));
        }
        self.body
            .iter_mut()
            .for_each(|w| *w = [Wrench::default(); CATEGORIES]);
        self.solid_dissipation = 0.0;
    }
    /// Adds force `f` acting at `x` on a node or (directly) on a body.
    pub(crate) fn apply(&mut self, bodies: &[Body], at: PointRef, x: &V3, f: V3, cat: Category) {
        match at {
            PointRef::Node(n) => self.nodal[cat as usize][n] += f,
            PointRef::Body(b, _) => self.apply_to_body(bodies, b, x, f, cat),
        }
    }
    /// Adds the tension of an element along a path of points (a muscle, a spring):
    /// −g_j·F on point j, with g_j = ∂l/∂x_j, its `internal` part and its `damping`
    /// part each in its category.
    pub(crate) fn apply_axial(
        &mut self,
        bodies: &[Body],
        points: &[PointRef],
        positions: &[PathPoint],
        gradients: &[V3],
        internal: f64,
        damping: f64,
    ) {
        for (j, p) in points.iter().enumerate() {
            let x = &positions[j].position;
            self.apply(bodies, *p, x, -gradients[j] * internal, Category::Internal);
            self.apply(bodies, *p, x, -gradients[j] * damping, Category::Damping);
        }
    }
    /// Adds force `f` acting at `x` on body `b`: the force, and its moment about the centre.
    pub(crate) fn apply_to_body(
        &mut self,
        bodies: &[Body],
        b: usize,
        x: &V3,
        f: V3,
        cat: Category,
    ) {
        let w = &mut self.body[b][cat as usize];
        w.force += f;
        w.moment += (x - bodies[b].center).cross(&f);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::test_models::{free_body, free_nodes};

    #[test]
    fn a_force_at_a_body_point_gives_the_force_and_its_moment_about_the_centre() {
        // Body centre c = (1, 0, 0); f = (0, 0, 2) at x = (1, 0.5, 0):
        // (x − c) × f = (0, 0.5, 0) × (0, 0, 2) = (0.5·2 − 0·0, 0·0 − 0·2, 0) = (1, 0, 0).
        let bodies = [free_body(V3::new(1.0, 0.0, 0.0), 2.0, 0.1)];
        let mut forces = Forces::new(0, 1);
        let at = PointRef::Body(0, V3::new(0.0, 0.5, 0.0));
        let x = V3::new(1.0, 0.5, 0.0);
        forces.apply(&bodies, at, &x, V3::new(0.0, 0.0, 2.0), Category::Damping);
        let w = forces.body[0][Category::Damping as usize];
        assert_eq!(w.force, V3::new(0.0, 0.0, 2.0));
        assert_eq!(w.moment, V3::new(1.0, 0.0, 0.0));
        // Nothing leaks into the other categories.
        assert_eq!(
            forces.body[0][Category::Internal as usize],
            Wrench::default()
        );
    }

    #[test]
    fn a_force_on_a_node_adds_to_that_node_and_category_only() {
        let bodies: [Body; 0] = [];
        let mut forces = Forces::new(2, 0);
        let f = V3::new(1.0, -2.0, 3.0);
        forces.apply(
            &bodies,
            PointRef::Node(1),
            &V3::zeros(),
            f,
            Category::External,
        );
        forces.apply(
            &bodies,
            PointRef::Node(1),
            &V3::zeros(),
            f,
            Category::External,
        );
        assert_eq!(forces.nodal[Category::External as usize][1], 2.0 * f);
        assert_eq!(forces.nodal[Category::External as usize][0], V3::zeros());
        assert_eq!(forces.nodal[Category::Internal as usize][1], V3::zeros());
        forces.clear();
        assert_eq!(forces.nodal[Category::External as usize][1], V3::zeros());
    }

    #[test]
    fn a_body_point_moves_with_the_body() {
        // A point at offset r = (0, 0.5, 0) on a body at c = (1, 0, 0) translating at
        // v = (0, 0, 3) and spinning at ω = (0, 0, 2): x = c + r = (1, 0.5, 0) and
        // v + ω × r = (0, 0, 3) + (0·0 − 2·0.5, 2·0 − 0·0, 0) = (−1, 0, 3).
        let mut body = free_body(V3::new(1.0, 0.0, 0.0), 2.0, 0.1);
        body.velocity = V3::new(0.0, 0.0, 3.0);
        body.angular_velocity = V3::new(0.0, 0.0, 2.0);
        let nodes = free_nodes(&[(V3::new(4.0, 5.0, 6.0), 1.0)]);
        let p = PointRef::Body(0, V3::new(0.0, 0.5, 0.0)).state(&nodes, &[body]);
        assert_eq!(p.position, V3::new(1.0, 0.5, 0.0));
        assert_eq!(p.velocity, V3::new(-1.0, 0.0, 3.0));
        let n = PointRef::Node(0).state(&nodes, &[]);
        assert_eq!(n.position, V3::new(4.0, 5.0, 6.0));
    }
}
