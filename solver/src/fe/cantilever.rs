//! The generated solid the engine's benchmarks time: a block of 10 mm bone
//! hexahedra (Neo-Hookean, the default hourglass control), clamped at x = 0 and
//! loaded by a constant 100 N at the middle of its free end. `armsim bench --solid`
//! and `cargo bench --bench solid` build it, so their figures are of one model.

use std::collections::BTreeMap;

use nalgebra::Vector3;

use crate::fe::curve::Curve;
use crate::fe::mesh;
use crate::fe::model::{Control, Element, Load, Material, Model, Motion, Node, RigidBody};

/// The edge of every hexahedron [m].
pub const ELEMENT_SIZE: f64 = 0.01;

/// Divisions a ≤ b ≤ c with a·b·c = `elements` exactly, as near a cube as the
/// factors allow (10 000 → 20 × 20 × 25; a prime gives 1 × 1 × n).
pub fn divisions_for(elements: usize) -> [usize; 3] {
    let n = elements.max(1);
    let mut best = [1, 1, n];
    let spread = |d: &[usize; 3]| d[2] as f64 / d[0] as f64;
    let mut a = 1;
    while a * a * a <= n {
        if n % a == 0 {
            let m = n / a;
            let mut b = a;
            while b * b <= m {
                if m % b == 0 {
                    let d = [a, b, m / b];
                    if spread(&d) < spread(&best) {
                        best = d;
                    }
                }
                b += 1;
            }
        }
        a += 1;
    }
    best
}

/// The cantilever of `divisions` hexahedra (along x, y, z), with its end time far
/// beyond any benchmark's steps and no energy-balance abort (its relative error is
/// noise in the first steps).
pub fn cantilever(divisions: [usize; 3]) -> Model {
    let size = Vector3::new(
        divisions[0] as f64,
        divisions[1] as f64,
        divisions[2] as f64,
    ) * ELEMENT_SIZE;
    let (nodes, elements) = mesh::block(Vector3::zeros(), size, divisions);
    let mut materials = BTreeMap::new();
    materials.insert(
        "bone".to_string(),
        Material::NeoHookean {
            density: 2000.0,
            young: 1.8e10,
            poisson: 0.3,
            hourglass: None,
        },
    );
    let clamped: Vec<usize> = (0..nodes.len()).filter(|&i| nodes[i].x == 0.0).collect();
    let tip = mesh::node_index(divisions, divisions[0], divisions[1] / 2, divisions[2] / 2);
    Model {
        title: format!(
            "cantilever: {} × {} × {} hex8",
            divisions[0], divisions[1], divisions[2]
        ),
        nodes: nodes.iter().map(|p| Node::at(p.x, p.y, p.z)).collect(),
        materials,
        elements: elements
            .iter()
            .map(|e| Element::Hex8 {
                nodes: *e,
                material: "bone".into(),
                part: None,
            })
            .collect(),
        rigid_bodies: vec![RigidBody {
            name: "clamp".into(),
            nodes: clamped,
            motion: Motion::Fixed,
            ..RigidBody::default()
        }],
        loads: vec![Load::NodeForce {
            node: tip,
            force: Vector3::new(0.0, -100.0, 0.0),
            curve: Some(Curve::Constant { value: 1.0 }),
        }],
        control: Control {
            end_time: 1e6,
            energy_error_threshold: None,
            ..Control::default()
        },
        ..Model::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn divisions_multiply_to_the_count_and_are_as_near_a_cube_as_its_factors() {
        // By hand: 1000 = 10³; 10 000 = 20·20·25 (2⁴5⁴: no cube); 100 000 = 40·50·50;
        // 7 (prime) = 1·1·7; 12 = 2·2·3.
        assert_eq!(divisions_for(1000), [10, 10, 10]);
        assert_eq!(divisions_for(10_000), [20, 20, 25]);
        assert_eq!(divisions_for(100_000), [40, 50, 50]);
        assert_eq!(divisions_for(7), [1, 1, 7]);
        assert_eq!(divisions_for(12), [2, 2, 3]);
    }

    #[test]
    fn the_cantilever_has_its_elements_and_clamps_one_face() {
        // 2 × 3 × 4 hexahedra: 3·4·5 = 60 nodes, of which the x = 0 face's 4·5 = 20
        // are clamped.
        let m = cantilever([2, 3, 4]);
        assert_eq!(m.elements.len(), 24);
        assert_eq!(m.nodes.len(), 60);
        assert_eq!(m.rigid_bodies[0].nodes.len(), 20);
    }
}
