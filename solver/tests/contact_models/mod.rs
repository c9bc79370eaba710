//! Model builders shared by the contact tests: a fixed plane, a block of
//! hexahedra with its exterior as a surface, a rubber-like material, a contact
//! with the defaults. Each test file uses a part of it.
#![allow(dead_code)]

use nalgebra::Vector3;
use solver::fe::mesh::block;
use solver::fe::model::{
    Contact, Element, Material, Model, Motion, Node, Penalty, RigidBody, Surface,
};

type V3 = Vector3<f64>;

pub const G: f64 = 9.81;

/// Adds a square of side `2·half` centred at `center` with unit normal `normal`
/// (its facet counter-clockwise seen from that side), its corners slaved to a
/// fixed rigid body; returns the surface's name.
pub fn add_plane(model: &mut Model, name: &str, center: V3, normal: V3, half: f64) -> String {
    let n = normal.normalize();
    let u = if n.x.abs() < 0.9 { V3::x() } else { V3::y() };
    let e1 = (u - n * u.dot(&n)).normalize();
    let e2 = n.cross(&e1);
    let first = model.nodes.len();
    for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
        let p = center + e1 * (a * half) + e2 * (b * half);
        model.nodes.push(Node::at(p.x, p.y, p.z));
    }
    let corners: Vec<usize> = (first..first + 4).collect();
    model.rigid_bodies.push(RigidBody {
        name: name.into(),
        nodes: corners.clone(),
        motion: Motion::Fixed,
        ..RigidBody::default()
    });
    model.surfaces.push(Surface {
        name: name.into(),
        facets: vec![corners],
        ..Surface::default()
    });
    name.into()
}

/// Adds a neo-Hookean mesh (part `part`, its exterior faces as the surface named
/// after the part); returns the model indices of its nodes.
pub fn add_mesh(
    model: &mut Model,
    part: &str,
    nodes: &[V3],
    hexes: &[[usize; 8]],
    material: Material,
) -> Vec<usize> {
    let first = model.nodes.len();
    model
        .nodes
        .extend(nodes.iter().map(|p| Node::at(p.x, p.y, p.z)));
    model.parts.push(part.into());
    model.materials.insert(part.into(), material);
    model.elements.extend(hexes.iter().map(|h| Element::Hex8 {
        nodes: h.map(|n| n + first),
        material: part.into(),
        part: Some(part.into()),
    }));
    model.surfaces.push(Surface {
        name: part.into(),
        parts: vec![part.into()],
        ..Surface::default()
    });
    (first..model.nodes.len()).collect()
}

/// Adds a neo-Hookean block of hexahedra (part `part`) and a surface of its
/// exterior named after the part; returns the first node index.
pub fn add_block(
    model: &mut Model,
    part: &str,
    origin: V3,
    size: V3,
    divisions: [usize; 3],
    material: Material,
) -> usize {
    let (x, hexes) = block(origin, size, divisions);
    add_mesh(model, part, &x, &hexes, material)[0]
}

pub fn rubber(young: f64) -> Material {
    Material::NeoHookean {
        density: 1000.0,
        young,
        poisson: 0.3,
        hourglass: None,
    }
}

pub fn contact(surface: &str, nodes_of: &str) -> Contact {
    Contact {
        name: format!("{nodes_of} on {surface}"),
        surface: surface.into(),
        nodes: None,
        nodes_of: Some(nodes_of.into()),
        two_way: false,
        penalty: Penalty::default(),
        thickness: 0.0,
        max_penetration: None,
        friction: 0.0,
        friction_velocity: None,
        damping_ratio: 0.0,
    }
}
