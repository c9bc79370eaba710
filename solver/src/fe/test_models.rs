//! Small models and run-time pieces the engine's unit tests share.

use nalgebra::Vector3;

use crate::fe::assembly::Nodes;
use crate::fe::elements::muscle::MuscleMaterial;
use crate::fe::error::SimError;
use crate::fe::forces::{Forces, State};
use crate::fe::mesh;
use crate::fe::model::{Element, ForceLaw, MassLump, Material, Model, Motion, Node, RigidBody};
use crate::fe::rigid::Body;
use crate::fe::step::StableStep;

type V3 = Vector3<f64>;

/// Free nodes at the given (position, mass), at rest; those with mass are integrated.
pub(crate) fn free_nodes(points: &[(V3, f64)]) -> Nodes {
    Nodes {
        x: points.iter().map(|p| p.0).collect(),
        v: vec![V3::zeros(); points.len()],
        mass: points.iter().map(|p| p.1).collect(),
        owner: vec![None; points.len()],
        integrated: points.iter().map(|p| p.1 > 0.0).collect(),
    }
}

/// A free body at rest: one lump of `mass` at `center` with `inertia` about every axis.
pub(crate) fn free_body(center: V3, mass: f64, inertia: f64) -> Body {
    let lump = MassLump {
        mass,
        center,
        inertia: [
            [inertia, 0.0, 0.0],
            [0.0, inertia, 0.0],
            [0.0, 0.0, inertia],
        ],
    };
    let def = RigidBody {
        extra_mass: vec![lump],
        ..RigidBody::default()
    };
    Body::new(&def, &[]).unwrap()
}

/// One hexahedron filling the unit cube: node positions and its connectivity.
pub(crate) fn unit_cube() -> (Vec<V3>, [usize; 8]) {
    let (nodes, elements) = mesh::block(V3::zeros(), V3::new(1.0, 1.0, 1.0), [1, 1, 1]);
    (nodes, elements[0])
}

/// A free block of `divisions` neo-Hookean hex8 elements (E = 1 MPa, ν = 0.3,
/// ρ = 1000 kg/m³, part "tissue") filling [0, 0.01·divisions] m, no loads, whose
/// nodes start with the velocity (`rate`·x, 0, 0): a uniform stretch along x at the
/// rate `rate` [1/s]. Its first step keeps the stretch uniform (the forces at rest
/// are zero), so the element state after it has a closed form.
pub(crate) fn stretching_block(divisions: [usize; 3], rate: f64) -> Model {
    let size = V3::new(
        divisions[0] as f64,
        divisions[1] as f64,
        divisions[2] as f64,
    ) * 0.01;
    let (nodes, hexes) = mesh::block(V3::zeros(), size, divisions);
    let material = Material::NeoHookean {
        density: 1000.0,
        young: 1e6,
        poisson: 0.3,
        hourglass: None,
    };
    Model {
        nodes: nodes
            .iter()
            .map(|p| Node {
                position: *p,
                velocity: V3::new(rate * p.x, 0.0, 0.0),
                mass: 0.0,
            })
            .collect(),
        parts: vec!["bone".into(), "tissue".into()],
        materials: [("flesh".to_string(), material)].into(),
        elements: hexes
            .into_iter()
            .map(|nodes| Element::Hex8 {
                nodes,
                material: "flesh".into(),
                part: Some("tissue".into()),
            })
            .collect(),
        ..Model::default()
    }
}

/// Mass `m` [kg] on a linear spring `k` [N/m] of rest length 1 m along x whose
/// other end (node 0) is fixed: element 0 is the spring, node 1 the mass.
pub(crate) fn mass_on_spring(k: f64, m: f64) -> Model {
    Model {
        nodes: vec![
            Node::at(0.0, 0.0, 0.0),
            Node::at(1.0, 0.0, 0.0).with_mass(m),
        ],
        elements: vec![Element::Spring {
            nodes: [0, 1],
            stiffness: ForceLaw::Linear(k),
            damping: None,
            rest_length: None,
            tension_only: false,
            part: None,
        }],
        rigid_bodies: vec![RigidBody {
            name: "anchor".into(),
            nodes: vec![0],
            motion: Motion::Fixed,
            ..RigidBody::default()
        }],
        ..Model::default()
    }
}

/// Runs one force term at `time` on `nodes` and `bodies` from zero forces and an
/// unbounded step; returns the forces it added and the stable step it reported.
pub(crate) fn evaluate_term(
    nodes: &Nodes,
    bodies: &[Body],
    time: f64,
    term: impl FnOnce(&State, &mut Forces, &mut StableStep) -> Result<(), SimError>,
) -> Result<(Forces, StableStep), SimError> {
    let mut forces = Forces::new(nodes.x.len(), bodies.len());
    let mut stable = StableStep::default();
    let at = State {
        time,
        nodes,
        bodies,
    };
    term(&at, &mut forces, &mut stable)?;
    Ok((forces, stable))
}

/// Two unit hex8 side by side along x (12 nodes; nodes 1, 4, 7, 10 shared) of
/// density 1000 kg/m³, then a point mass and a muscle ending on shared node 1.
pub(crate) fn two_cubes() -> Model {
    let (positions, connectivity) = mesh::block(V3::zeros(), V3::new(2.0, 1.0, 1.0), [2, 1, 1]);
    let mut model = Model {
        nodes: positions.iter().map(|p| Node::at(p.x, p.y, p.z)).collect(),
        ..Model::default()
    };
    model.materials.insert(
        "gel".into(),
        Material::NeoHookean {
            density: 1000.0,
            young: 1e5,
            poisson: 0.3,
            hourglass: None,
        },
    );
    model.materials.insert(
        "flexor".into(),
        Material::Muscle(MuscleMaterial::table2_flexor()),
    );
    for nodes in connectivity {
        model.elements.push(Element::Hex8 {
            nodes,
            material: "gel".into(),
            part: None,
        });
    }
    model.elements.push(Element::PointMass {
        node: 1,
        mass: 0.25,
    });
    model.elements.push(Element::Muscle {
        name: "m".into(),
        origin: 0,
        insertion: 1,
        via: vec![],
        material: "flexor".into(),
        pcsa: 1e-4,
        l_opt: 1.0,
        c_sh: 0.5,
        mass: 0.5,
        activation: 0.0,
        part: None,
    });
    model
}
