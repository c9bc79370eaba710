//! Structured meshes of 8-node hexahedra.
//!
//! [`block`] numbers nodes lexicographically, x fastest:
//! node (i, j, k), 0 ≤ i ≤ nx, 0 ≤ j ≤ ny, 0 ≤ k ≤ nz, has index
//! `i + (nx+1)·(j + (ny+1)·k)` and position origin + (i·size.x/nx, j·size.y/ny, k·size.z/nz).
//! Element (i, j, k), 0 ≤ i < nx …, has index `i + nx·(j + ny·k)` and nodes in the
//! standard hexahedron order of [`crate::fe::elements::hex8`]: the bottom face
//! (k) counter-clockwise seen from +z — (i,j,k), (i+1,j,k), (i+1,j+1,k), (i,j+1,k) —
//! then the top face (k+1) in the same order. Every element has positive volume.

use nalgebra::Vector3;

/// Index of node (i, j, k) in a [`block`] with `divisions` = [nx, ny, nz].
pub fn node_index(divisions: [usize; 3], i: usize, j: usize, k: usize) -> usize {
    let [nx, ny, _] = divisions;
    i + (nx + 1) * (j + (ny + 1) * k)
}

/// A structured block of `divisions[0] × divisions[1] × divisions[2]` hexahedra
/// filling the box [origin, origin + size]. Returns (node positions, element
/// connectivity). A division of 0 gives no elements.
pub fn block(
    origin: Vector3<f64>,
    size: Vector3<f64>,
    divisions: [usize; 3],
) -> (Vec<Vector3<f64>>, Vec<[usize; 8]>) {
    let [nx, ny, nz] = divisions;
    let mut nodes = Vec::with_capacity((nx + 1) * (ny + 1) * (nz + 1));
    // A division of zero has one layer of nodes and no elements; avoid 0/0.
    let step = |s: f64, n: usize| if n == 0 { 0.0 } else { s / n as f64 };
    let (hx, hy, hz) = (step(size.x, nx), step(size.y, ny), step(size.z, nz));
    for k in 0..=nz {
        for j in 0..=ny {
            for i in 0..=nx {
                nodes.push(origin + Vector3::new(i as f64 * hx, j as f64 * hy, k as f64 * hz));
            }
        }
    }
    let mut elements = Vec::with_capacity(nx * ny * nz);
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let n =
                    |di: usize, dj: usize, dk: usize| node_index(divisions, i + di, j + dj, k + dk);
                elements.push([
                    n(0, 0, 0),
                    n(1, 0, 0),
                    n(1, 1, 0),
                    n(0, 1, 0),
                    n(0, 0, 1),
                    n(1, 0, 1),
                    n(1, 1, 1),
                    n(0, 1, 1),
                ]);
            }
        }
    }
    (nodes, elements)
}

/// The 2×2×2 interior nodes of a 3×3×3 `block` moved by fixed, irregular fractions
/// of the element size (up to 10 % per axis): the distorted patch of the patch test,
/// where a uniform strain must still come out exactly. Boundary nodes stay, so the
/// block's faces remain flat.
pub fn distorted_patch(
    origin: Vector3<f64>,
    size: Vector3<f64>,
) -> (Vec<Vector3<f64>>, Vec<[usize; 8]>) {
    const N: usize = 3;
    const SHIFTS: [[f64; 3]; 8] = [
        [0.07, -0.05, 0.03],
        [-0.1, 0.02, 0.08],
        [0.04, 0.09, -0.06],
        [-0.03, -0.08, 0.05],
        [0.1, 0.01, -0.09],
        [-0.06, 0.07, 0.02],
        [0.02, -0.04, -0.1],
        [0.08, 0.06, 0.07],
    ];
    let (mut nodes, elements) = block(origin, size, [N, N, N]);
    let cell = size / N as f64;
    let mut s = 0;
    for k in 1..N {
        for j in 1..N {
            for i in 1..N {
                nodes[node_index([N, N, N], i, j, k)] +=
                    Vector3::from(SHIFTS[s]).component_mul(&cell);
                s += 1;
            }
        }
    }
    (nodes, elements)
}

/// The nodes of an element as an array, for [`crate::fe::elements::hex8::Hex8`].
pub fn element_nodes(nodes: &[Vector3<f64>], element: &[usize; 8]) -> [Vector3<f64>; 8] {
    element.map(|n| nodes[n])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::elements::hex8::Hex8;

    #[test]
    fn counts_numbering_and_positions() {
        let (nodes, elements) = block(
            Vector3::new(1.0, 2.0, 3.0),
            Vector3::new(2.0, 3.0, 4.0),
            [2, 3, 4],
        );
        assert_eq!(nodes.len(), 3 * 4 * 5);
        assert_eq!(elements.len(), 2 * 3 * 4);
        // node (i, j, k) = (1, 2, 3): index 1 + 3·(2 + 4·3) = 43 at origin + (1, 2, 3)
        assert_eq!(node_index([2, 3, 4], 1, 2, 3), 43);
        assert!((nodes[43] - Vector3::new(2.0, 4.0, 6.0)).norm() < 1e-12);
        // element 0: the standard order around the origin corner.
        assert_eq!(elements[0], [0, 1, 4, 3, 12, 13, 16, 15]);
    }

    #[test]
    fn every_element_is_valid_and_volumes_add_up() {
        let size = Vector3::new(1.0, 0.2, 0.3);
        let (nodes, elements) = block(Vector3::zeros(), size, [5, 2, 3]);
        let total: f64 = elements
            .iter()
            .map(|e| {
                Hex8::new(&element_nodes(&nodes, e))
                    .expect("valid element")
                    .volume()
            })
            .sum();
        assert!((total - size.x * size.y * size.z).abs() < 1e-12);
    }

    #[test]
    fn zero_divisions_give_no_elements() {
        let (nodes, elements) = block(Vector3::zeros(), Vector3::new(1.0, 1.0, 1.0), [0, 1, 1]);
        assert_eq!(nodes.len(), 4);
        assert!(elements.is_empty());
    }
}
