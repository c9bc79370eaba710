//! Model → run-time model: what `Simulation::new` builds from a validated
//! [`Model`] before the first force evaluation.
//!
//! Every element becomes its run-time form and lumps its mass onto its nodes
//! (`elements.rs`), rigid bodies take their mass and inertia from the final node
//! masses, via points and beam ends on bodies become body-frame offsets, and joints are set up in
//! the initial configuration; surfaces and contacts are built (`contact/`). What the deck checks cannot see (a free node that
//! something acts on but has no mass, a massless free body) is an error naming the
//! deck path.

use nalgebra::Vector3;

use crate::fe::contact::surface::{build_surfaces, SurfaceSet};
use crate::fe::contact::{build_contact, ContactState};
use crate::fe::deck;
use crate::fe::error::SimError;
use crate::fe::forces::beam::BeamElement;
use crate::fe::forces::discrete::DiscreteElement;
use crate::fe::forces::muscle::Muscle;
use crate::fe::forces::solid::{Solid, SolidForceBuffers};
use crate::fe::forces::PointRef;
use crate::fe::joints::{JointKind, JointState, SpringLaw};
use crate::fe::model::{Joint, Load, Model};
use crate::fe::rigid::Body;

mod elements;

type V3 = Vector3<f64>;

/// The nodes at run time.
#[derive(Clone, Debug)]
pub(crate) struct Nodes {
    pub x: Vec<V3>,
    /// Velocities at the last half step (slaved nodes: their body's motion).
    pub v: Vec<V3>,
    /// Lumped masses: own + element shares + point masses (+ mass scaling).
    pub mass: Vec<f64>,
    /// The rigid body a node is slaved to.
    pub owner: Vec<Option<usize>>,
    /// Free nodes with mass: integrated by the nodal update.
    pub integrated: Vec<bool>,
}

/// Where a model element lives at run time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Slot {
    Solid(usize),
    Muscle(usize),
    Discrete(usize),
    Beam(usize),
    PointMass,
}

/// The run-time elements, by kind, and the slot of each model element.
#[derive(Clone, Debug, Default)]
pub(crate) struct Elements {
    pub solids: Vec<Solid>,
    pub muscles: Vec<Muscle>,
    pub discretes: Vec<DiscreteElement>,
    pub beams: Vec<BeamElement>,
    /// `slots[e]`: where model element e is.
    pub slots: Vec<Slot>,
    /// The solids' nodal forces of the chunks being evaluated.
    pub solid_forces: SolidForceBuffers,
}

/// Everything `Simulation::new` needs from the model, at t = 0.
#[derive(Clone, Debug)]
pub(crate) struct Assembly {
    pub nodes: Nodes,
    pub elements: Elements,
    pub bodies: Vec<Body>,
    pub joints: Vec<JointState>,
    pub surfaces: Vec<SurfaceSet>,
    pub contacts: Vec<ContactState>,
    /// Mass added by mass scaling [kg].
    pub added_mass: f64,
}

/// What elements add to the nodes while they are built.
struct NodeTally {
    mass: Vec<f64>,
    /// Nodes that an element or a load acts on (a free one needs mass).
    used: Vec<bool>,
    added_mass: f64,
}

/// Validates the model and builds its run-time form.
pub(crate) fn assemble(model: &Model) -> Result<Assembly, SimError> {
    deck::validate(model)?;
    let x: Vec<V3> = model.nodes.iter().map(|n| n.position).collect();
    let mut tally = NodeTally {
        mass: model.nodes.iter().map(|n| n.mass).collect(),
        used: vec![false; model.nodes.len()],
        added_mass: 0.0,
    };
    let mut elements = Elements::default();
    for (i, e) in model.elements.iter().enumerate() {
        let slot = elements.add(i, e, model, &x, &mut tally)?;
        elements.slots.push(slot);
    }
    let (bodies, owner, v) = rigid_bodies(model, &x, &tally.mass)?;
    // Via points were given at their initial global position: now the bodies are known.
    for m in &mut elements.muscles {
        for p in &mut m.path {
            if let PointRef::Body(b, position) = *p {
                *p = PointRef::Body(b, bodies[b].offset_of_initial(&position));
            }
        }
    }
    // Beam ends likewise; and each body lends its mass to its beams' stable steps.
    let mut beams_on = vec![0usize; bodies.len()];
    for beam in &elements.beams {
        beam.bodies.iter().for_each(|&b| beams_on[b] += 1);
    }
    for beam in &mut elements.beams {
        for k in 0..2 {
            let b = beam.bodies[k];
            beam.offsets[k] = bodies[b].offset_of_initial(&beam.offsets[k]);
            beam.shares[k] = beams_on[b] as f64;
        }
    }
    for l in &model.loads {
        if let Load::NodeForce { node, .. } = l {
            tally.used[*node] = true;
        }
    }
    let surfaces = build_surfaces(model, &x)?;
    let contacts = model
        .contacts
        .iter()
        .enumerate()
        .map(|(c, def)| build_contact(model, c, def, &surfaces))
        .collect::<Result<Vec<_>, _>>()?;
    // Contact forces act on the secondary nodes and the main facets' corners.
    for contact in &contacts {
        for pass in &contact.passes {
            pass.nodes.iter().for_each(|&n| tally.used[n] = true);
            surfaces[pass.main]
                .nodes
                .iter()
                .for_each(|&n| tally.used[n] = true);
        }
    }
    let integrated = integrated_nodes(&tally.mass, &owner, &tally.used)?;
    let joints = model.joints.iter().map(|j| joint(j, &bodies)).collect();
    Ok(Assembly {
        nodes: Nodes {
            x,
            v,
            mass: tally.mass,
            owner,
            integrated,
        },
        elements,
        bodies,
        joints,
        surfaces,
        contacts,
        added_mass: tally.added_mass,
    })
}

/// The rigid bodies from the final node masses, each node's owner, and the node
/// velocities with the slaved nodes' replaced by their body's motion.
#[allow(clippy::type_complexity)]
fn rigid_bodies(
    model: &Model,
    x: &[V3],
    mass: &[f64],
) -> Result<(Vec<Body>, Vec<Option<usize>>, Vec<V3>), SimError> {
    let mut v: Vec<V3> = model.nodes.iter().map(|n| n.velocity).collect();
    let mut owner = vec![None; model.nodes.len()];
    let mut bodies = Vec::with_capacity(model.rigid_bodies.len());
    for (b, def) in model.rigid_bodies.iter().enumerate() {
        let points: Vec<(f64, V3)> = def.nodes.iter().map(|&k| (mass[k], x[k])).collect();
        // Body::new's messages start with the field they are about ("nodes: …").
        let body = Body::new(def, &points).map_err(|msg| match msg.split_once(": ") {
            Some((field, m)) => SimError::invalid(format!("rigid_bodies[{b}].{field}"), m),
            None => SimError::invalid(format!("rigid_bodies[{b}]"), msg),
        })?;
        for &k in &def.nodes {
            owner[k] = Some(b);
            v[k] = body.point_velocity(&x[k]);
        }
        bodies.push(body);
    }
    Ok((bodies, owner, v))
}

/// Which nodes the nodal update integrates: free nodes with mass. A free node that
/// something acts on but has no mass is an error (it would get an infinite acceleration).
fn integrated_nodes(
    mass: &[f64],
    owner: &[Option<usize>],
    used: &[bool],
) -> Result<Vec<bool>, SimError> {
    let mut integrated = vec![false; mass.len()];
    for k in 0..mass.len() {
        if owner[k].is_none() {
            if mass[k] > 0.0 {
                integrated[k] = true;
            } else if used[k] {
                return Err(SimError::invalid(
                    format!("nodes[{k}].mass"),
                    "a free node that elements or loads act on needs mass (its own, a point mass or an element's)",
                ));
            }
        }
    }
    Ok(integrated)
}

/// A joint in the initial configuration.
fn joint(j: &Joint, bodies: &[Body]) -> JointState {
    // What only a hinge has: its axis, angle, spring and damper.
    let (kind, axis, initial_angle, spring, damping, reference) = match j {
        Joint::Revolute {
            axis,
            initial_angle,
            spring,
            damping,
            reference,
            ..
        } => (
            JointKind::Revolute,
            Some(*axis),
            *initial_angle,
            SpringLaw::from_def(spring.as_ref()),
            *damping,
            *reference,
        ),
        Joint::Spherical { .. } => (JointKind::Spherical, None, 0.0, SpringLaw::None, 0.0, None),
        Joint::Locked { .. } => (JointKind::Locked, None, 0.0, SpringLaw::None, 0.0, None),
    };
    let (Joint::Revolute {
        name,
        body_a,
        body_b,
        point,
        penalty_stiffness,
        ..
    }
    | Joint::Spherical {
        name,
        body_a,
        body_b,
        point,
        penalty_stiffness,
    }
    | Joint::Locked {
        name,
        body_a,
        body_b,
        point,
        penalty_stiffness,
    }) = j;
    JointState::new(
        name.clone(),
        kind,
        *body_a,
        *body_b,
        *point,
        axis,
        initial_angle,
        spring,
        damping,
        *penalty_stiffness,
        reference,
        bodies,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::error::DeckError;
    use crate::fe::model::{Element, MassLump, Motion, Node, RigidBody, ViaPoint};
    use crate::fe::test_models::{mass_on_spring, two_cubes};

    /// The deck path and message of an invalid-model error.
    fn invalid_path(result: Result<Assembly, SimError>) -> (String, String) {
        match result {
            Err(SimError::Deck(DeckError::Invalid { path, message })) => (path, message),
            other => panic!("expected an invalid-model error, got {other:?}"),
        }
    }

    #[test]
    fn what_makes_no_simulation_is_named_by_its_deck_path() {
        // Each case spoils the mass on a spring in one way; the error names the value.
        let no_mass: fn(&mut Model) = |m| m.nodes[1].mass = 0.0;
        let missing_node: fn(&mut Model) = |m| {
            if let Element::Spring { nodes, .. } = &mut m.elements[0] {
                nodes[1] = 7;
            }
        };
        let massless_body: fn(&mut Model) = |m| {
            m.rigid_bodies.push(RigidBody {
                extra_mass: vec![MassLump::default()],
                motion: Motion::Free,
                ..RigidBody::default()
            })
        };
        let cases = [
            // The spring's free end without mass (what the deck check cannot see).
            (no_mass, "nodes[1].mass", "needs mass"),
            // A reference to a node that is not there (the deck check, run first).
            (
                missing_node,
                "elements[0].nodes[1]",
                "node 7 does not exist",
            ),
            // A free body with nothing to move (Body::new's field, under its body).
            (massless_body, "rigid_bodies[1].nodes", "needs mass"),
        ];
        for (spoil, expected_path, expected_message) in cases {
            let mut model = mass_on_spring(200.0, 2.0);
            spoil(&mut model);
            let (path, message) = invalid_path(assemble(&model));
            assert_eq!(path, expected_path);
            assert!(message.contains(expected_message), "{path}: {message}");
        }
    }

    #[test]
    fn beam_ends_become_body_offsets_and_bodies_count_their_beams() {
        // Three bodies on a line (lumps at x = 0, 1, 2), beams 0–1 and 1–2 with ends
        // at x = 0.25 → 0.75 and 1.25 → 1.75: the offsets are the ends minus the
        // centres; the middle body carries two beams, the others one.
        use crate::fe::model::BeamSectionDef;
        let body = |x: f64| RigidBody {
            extra_mass: vec![MassLump {
                mass: 1.0,
                center: V3::new(x, 0.0, 0.0),
                inertia: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            }],
            ..RigidBody::default()
        };
        let beam = |bodies: [usize; 2], a: f64| Element::Beam {
            bodies,
            ends: [V3::new(a, 0.0, 0.0), V3::new(a + 0.5, 0.0, 0.0)],
            up: V3::z(),
            section: BeamSectionDef::Tube {
                outer_diameter: 0.01,
                wall: 0.002,
                young: 1e9,
                poisson: 0.3,
            },
            part: None,
        };
        let model = Model {
            rigid_bodies: vec![body(0.0), body(1.0), body(2.0)],
            elements: vec![beam([0, 1], 0.25), beam([1, 2], 1.25)],
            ..Model::default()
        };
        let a = assemble(&model).unwrap();
        assert_eq!(a.elements.slots, [Slot::Beam(0), Slot::Beam(1)]);
        let (b0, b1) = (&a.elements.beams[0], &a.elements.beams[1]);
        assert_eq!(
            b0.offsets,
            [V3::new(0.25, 0.0, 0.0), V3::new(-0.25, 0.0, 0.0)]
        );
        assert_eq!(
            b1.offsets,
            [V3::new(0.25, 0.0, 0.0), V3::new(-0.25, 0.0, 0.0)]
        );
        assert_eq!((b0.shares, b1.shares), ([1.0, 2.0], [2.0, 1.0]));
        assert!((b0.beam.length - 0.5).abs() < 1e-15);
        // Massless: the bodies keep their lumps' mass.
        assert!(a.bodies.iter().all(|b| b.mass == 1.0));
    }

    #[test]
    fn slaved_nodes_move_with_their_body_and_via_points_become_body_offsets() {
        // A body spinning at ω = (0, 0, 2) rad/s about its centre c = (1, 0, 0) (a lump
        // there) slaves node 0 at (1, 1, 0): its velocity is ω × (x − c) = (−2, 0, 0)
        // whatever the deck said. A via point given at (1, 0.5, 0) is the offset
        // (0, 0.5, 0) from c.
        let mut model = two_cubes();
        model
            .elements
            .retain(|e| matches!(e, Element::Muscle { .. }));
        model.nodes = vec![
            Node {
                velocity: V3::new(9.0, 9.0, 9.0),
                ..Node::at(1.0, 1.0, 0.0)
            },
            Node::at(3.0, 0.0, 0.0).with_mass(1.0),
            Node::at(0.0, 0.0, 0.0).with_mass(1.0),
        ];
        model.rigid_bodies = vec![RigidBody {
            nodes: vec![0],
            extra_mass: vec![MassLump {
                mass: 10.0,
                center: V3::new(1.0, 0.0, 0.0),
                inertia: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            }],
            angular_velocity: V3::new(0.0, 0.0, 2.0),
            ..RigidBody::default()
        }];
        if let Element::Muscle {
            origin,
            insertion,
            via,
            ..
        } = &mut model.elements[0]
        {
            *origin = 2;
            *insertion = 1;
            *via = vec![ViaPoint::Body {
                body: 0,
                position: V3::new(1.0, 0.5, 0.0),
            }];
        }
        let a = assemble(&model).unwrap();
        // The node's own mass is 0, so the centre is the lump's.
        assert_eq!(a.bodies[0].center, V3::new(1.0, 0.0, 0.0));
        assert_eq!(a.nodes.v[0], V3::new(-2.0, 0.0, 0.0));
        assert_eq!(a.nodes.owner, [Some(0), None, None]);
        assert!(!a.nodes.integrated[0]);
        assert_eq!(
            a.elements.muscles[0].path[1],
            PointRef::Body(0, V3::new(0.0, 0.5, 0.0))
        );
    }
}
