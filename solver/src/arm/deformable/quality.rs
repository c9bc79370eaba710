//! Element quality of the tissue mesh and the stable time step it allows.

use nalgebra::Vector3;

use crate::fe::elements::hex8::{jacobian, FACES, NATURAL_COORDINATES};

type V3 = Vector3<f64>;

/// The 12 edges of a hexahedron.
const EDGES: [[usize; 2]; 12] = [
    [0, 1],
    [1, 2],
    [2, 3],
    [3, 0],
    [4, 5],
    [5, 6],
    [6, 7],
    [7, 4],
    [0, 4],
    [1, 5],
    [2, 6],
    [3, 7],
];

/// Quality of one mesh, the extremes over its elements.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshQuality {
    /// Smallest determinant of the isoparametric Jacobian at an element corner
    /// [m³ per unit natural volume]: > 0 means no element is inverted.
    pub min_corner_jacobian: f64,
    /// Smallest scaled Jacobian: det of the three unit edges at a corner (1 for a box).
    pub min_scaled_jacobian: f64,
    /// Largest ratio of an element's longest to its shortest edge.
    pub max_aspect_ratio: f64,
    /// Shortest edge [m].
    pub smallest_edge: f64,
    /// Smallest characteristic length, volume over largest face area [m] (the
    /// explicit codes' element length; docs/solid-element.md §4).
    pub smallest_length: f64,
    /// smallest_length / wave speed [s]: the per-element estimate of the stable step
    /// (the engine's guaranteed bound is smaller, docs/solid-element.md §4).
    pub time_step_estimate: f64,
    /// The wave speed used [m/s].
    pub wave_speed: f64,
}

/// The scaled Jacobian at each corner: the determinant of the isoparametric
/// Jacobian there with its columns normalised. At a corner of a trilinear element the
/// columns are half the three edges leaving it along +ξ, +η, +ζ, so this is the usual
/// corner metric (1 for a box, sin of the angle for a sheared one, < 0 if inverted).
pub fn corner_scaled_jacobians(x: &[V3; 8]) -> [f64; 8] {
    NATURAL_COORDINATES.map(|c| {
        let j = jacobian(x, &V3::from(c));
        j.determinant() / (j.column(0).norm() * j.column(1).norm() * j.column(2).norm())
    })
}

fn face_area(x: &[V3; 8], face: &[usize; 4]) -> f64 {
    // a planar or warped quadrilateral: half the cross product of its diagonals
    let d1 = x[face[2]] - x[face[0]];
    let d2 = x[face[3]] - x[face[1]];
    0.5 * d1.cross(&d2).norm()
}

/// The quality of the elements `hexes` over `nodes`; `volume` gives an element's
/// volume and `wave_speed` the material's dilatational wave speed [m/s].
pub fn mesh_quality(
    nodes: &[V3],
    hexes: impl Iterator<Item = [usize; 8]>,
    wave_speed: f64,
    volume: impl Fn(&[V3; 8]) -> f64,
) -> MeshQuality {
    let mut q = MeshQuality {
        min_corner_jacobian: f64::INFINITY,
        min_scaled_jacobian: f64::INFINITY,
        max_aspect_ratio: 0.0,
        smallest_edge: f64::INFINITY,
        smallest_length: f64::INFINITY,
        time_step_estimate: f64::INFINITY,
        wave_speed,
    };
    for h in hexes {
        let x: [V3; 8] = h.map(|i| nodes[i]);
        for c in NATURAL_COORDINATES {
            let det = jacobian(&x, &V3::from(c)).determinant();
            q.min_corner_jacobian = q.min_corner_jacobian.min(det);
        }
        for s in corner_scaled_jacobians(&x) {
            q.min_scaled_jacobian = q.min_scaled_jacobian.min(s);
        }
        let lengths = EDGES.map(|[a, b]| (x[a] - x[b]).norm());
        let (lo, hi) = lengths
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(lo, hi), &l| {
                (lo.min(l), hi.max(l))
            });
        q.smallest_edge = q.smallest_edge.min(lo);
        q.max_aspect_ratio = q.max_aspect_ratio.max(hi / lo);
        let biggest_face = FACES
            .iter()
            .map(|f| face_area(&x, f))
            .fold(0.0f64, f64::max);
        q.smallest_length = q.smallest_length.min(volume(&x) / biggest_face);
    }
    q.time_step_estimate = q.smallest_length / wave_speed;
    q
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::elements::hex8::Hex8;
    use crate::fe::mesh::{block, element_nodes};

    #[test]
    fn a_box_is_perfect_and_a_sheared_box_is_not() {
        let (nodes, elements) = block(V3::zeros(), V3::new(0.02, 0.01, 0.005), [1, 1, 1]);
        let x = element_nodes(&nodes, &elements[0]);
        assert!(corner_scaled_jacobians(&x)
            .iter()
            .all(|s| (s - 1.0).abs() < 1e-12));
        let q = mesh_quality(&nodes, elements.iter().copied(), 100.0, |x| {
            Hex8::new(x).unwrap().volume()
        });
        // box: aspect 0.02/0.005 = 4, smallest edge 5 mm, length = V / largest face
        // = 0.005 (the thickness), dt = 0.005/100
        assert!((q.max_aspect_ratio - 4.0).abs() < 1e-12);
        assert!((q.smallest_edge - 0.005).abs() < 1e-15);
        assert!((q.smallest_length - 0.005).abs() < 1e-14);
        assert!((q.time_step_estimate - 5e-5).abs() < 1e-16);
        // det J at a corner of a box is (a/2)(b/2)(c/2)
        assert!((q.min_corner_jacobian - 0.01 * 0.005 * 0.0025).abs() < 1e-18);
        // shear the top face by 45° along x: the corners' scaled Jacobian is sin 45°
        // at the acute and obtuse corners alike
        let mut s = x;
        for p in &mut s[4..] {
            p.x += 0.005;
        }
        let sj = corner_scaled_jacobians(&s);
        assert!(
            sj.iter().all(|v| (v - 0.5f64.sqrt()).abs() < 1e-12),
            "{sj:?}"
        );
        // mirrored (inverted) element: negative everywhere
        let mut m = x;
        for p in &mut m {
            p.z = -p.z;
        }
        assert!(corner_scaled_jacobians(&m).iter().all(|v| *v < 0.0));
    }
}
