//! Structured meshes of 8-node hexahedra.
//!
//! [`block`] numbers nodes lexicographically, x fastest:
//! node (i, j, k), 0 ≤ i ≤ nx, 0 ≤ j ≤ ny, 0 ≤ k ≤ nz, has index
//! `i + (nx+1)·(j + (ny+1)·k)` and position origin + (i·size.x/nx, j·size.y/ny, k·size.z/nz).
//! Element (i, j, k), 0 ≤ i < nx …, has index `i + nx·(j + ny·k)` and nodes in the
//! standard hexahedron order of [`crate::fe::elements::hex8`]: the bottom face
//! (k) counter-clockwise seen from +z — (i,j,k), (i+1,j,k), (i+1,j+1,k), (i,j+1,k) —
//! then the top face (k+1) in the same order. Every element has positive volume.
//! [`ball`] maps such a block onto a ball (the cubed sphere), numbering kept.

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

/// A ball of `divisions³` hexahedra: the cubed sphere. The [`block`] of
/// `divisions` per side on the cube [−1, 1]³ (same node and element numbering and
/// orientation) with each node p moved radially to
/// x = center + radius · p · |p|∞ / |p|₂ (p = 0 stays at the centre), so that every
/// cube shell |p|∞ = r lands on the sphere of radius r·radius and the outer nodes
/// lie on the ball's surface. Returns (node positions, element connectivity).
///
/// Why this map: it keeps the block's one structured grid (no core block and six
/// caps to stitch), and it is homogeneous of degree one (x(λp) = λ x(p)): every
/// shell is a scaled copy of the outer one, and its Jacobian determinant is
/// (|p|∞/|p|₂)³ ≥ 3^(−3/2) everywhere, so the elements keep positive volumes (the
/// tests build every one from 1 to 16 divisions).
/// Where elements are worst: at the images of the cube's eight corners, on the
/// surface (and, less so, along the diagonals inward). There the map shrinks the
/// cells by |p|∞/|p|₂ = 1/√3 in every direction, to about a fifth of the volume of
/// a cell at a face centre (3^(−3/2) ≈ 0.19 as the mesh is refined; 0.21 at 8
/// divisions), and the surface cells meet three at a node at 120° instead of four
/// at 90°: the smallest and most skewed elements, which set the stable step. The
/// face centres (the poles ±x, ±y, ±z) carry the largest and most regular cells,
/// 2·radius/divisions across. An even `divisions` puts a node at the centre and
/// at each pole; an odd one puts a cell at the centre, a cube shrunk by 1/√3, as
/// small as the corner cells.
pub fn ball(
    center: Vector3<f64>,
    radius: f64,
    divisions: usize,
) -> (Vec<Vector3<f64>>, Vec<[usize; 8]>) {
    let n = divisions;
    // The block's connectivity; its positions come from the integer indices so
    // that the centre and the poles are exact ((2i − n)/n is 0 or ±1 exactly).
    let (mut nodes, elements) = block(Vector3::repeat(-1.0), Vector3::repeat(2.0), [n; 3]);
    let cube = |i: usize| {
        if n == 0 {
            0.0
        } else {
            (2.0 * i as f64 - n as f64) / n as f64
        }
    };
    for k in 0..=n {
        for j in 0..=n {
            for i in 0..=n {
                let p = Vector3::new(cube(i), cube(j), cube(k));
                let norm = p.norm();
                let scale = if norm > 0.0 { p.amax() / norm } else { 0.0 };
                nodes[node_index([n; 3], i, j, k)] = center + p * (radius * scale);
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

    /// Is node (i, j, k) of a ball of `n` divisions on the cube's surface?
    fn on_cube_surface(n: usize, i: usize, j: usize, k: usize) -> bool {
        [i, j, k].iter().any(|&c| c == 0 || c == n)
    }

    #[test]
    fn a_ball_s_surface_nodes_lie_on_its_sphere_and_shells_on_theirs() {
        // Node (i, j, k) sits on the cube shell |p|∞ = max|2i/n − 1| (in units of
        // the half side), which the map sends to the sphere of that radius times
        // `radius`: the outer shell to the ball's surface, the centre to the centre.
        let center = Vector3::new(0.1, -0.2, 0.3);
        let radius = 0.02;
        for n in [1, 2, 3, 6, 9] {
            let (nodes, elements) = ball(center, radius, n);
            assert_eq!(nodes.len(), (n + 1).pow(3));
            assert_eq!(elements.len(), n.pow(3));
            assert_eq!(
                elements,
                block(Vector3::zeros(), Vector3::repeat(1.0), [n; 3]).1
            );
            for k in 0..=n {
                for j in 0..=n {
                    for i in 0..=n {
                        let shell = [i, j, k]
                            .iter()
                            .map(|&c| (2.0 * c as f64 - n as f64).abs() / n as f64)
                            .fold(0.0, f64::max);
                        let r = (nodes[node_index([n; 3], i, j, k)] - center).norm();
                        assert!(
                            (r - shell * radius).abs() < 1e-15,
                            "n = {n}, node ({i}, {j}, {k}) at {r}, shell {shell}"
                        );
                        if on_cube_surface(n, i, j, k) {
                            assert!((r - radius).abs() < 1e-15);
                        }
                    }
                }
            }
        }
        // Even divisions: the centre node is the centre, the poles are on the axes.
        let (nodes, _) = ball(center, radius, 4);
        assert_eq!(nodes[node_index([4; 3], 2, 2, 2)], center);
        let pole = nodes[node_index([4; 3], 2, 2, 0)];
        assert!((pole - (center - Vector3::z() * radius)).norm() < 1e-18);
    }

    #[test]
    fn every_ball_element_has_positive_volume_and_the_ball_s_volume_converges() {
        // Positive volumes: Hex8::new rejects any element whose corner Jacobian is
        // not positive (relative to its mean), so building each one is the test.
        //
        // The volume: the trilinear elements fill exactly the region bounded by
        // their bilinear outer faces, whose corners lie on the sphere; between
        // each face and the sphere lies a lens. A face with edge vectors a, b
        // interpolates the sphere's height −|x|²/(2R) over it bilinearly, which
        // misses it by ((s − s²)|a|² + (t − t²)|b|²)/(2R), on average
        // (|a|² + |b|²)/(12R). On one cube face mapped to the sphere,
        // x = R(1, u, v)/ρ, ρ² = 1 + u² + v², with a = x_u·2/n, b = x_v·2/n,
        // |x_u|² = R²(1 + v²)/ρ⁴, |x_v|² = R²(1 + u²)/ρ⁴ and dA = R²/ρ³ du dv, so the
        // six faces miss ΔV = (2R³/n²) J with J = ∬_{[−1,1]²} (2 + u² + v²)/ρ⁷ du dv:
        // a relative error ΔV/V = C/n², C = 3J/(2π) ≈ 1.2194, to O(n⁻⁴).
        let radius: f64 = 0.05;
        let exact = 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3);
        let m = 400;
        let h = 2.0 / m as f64;
        let mut j_integral = 0.0;
        for a in 0..m {
            for b in 0..m {
                let (u, v) = (-1.0 + (a as f64 + 0.5) * h, -1.0 + (b as f64 + 0.5) * h);
                let rho2 = 1.0 + u * u + v * v;
                j_integral += (2.0 + u * u + v * v) / rho2.powf(3.5) * h * h;
            }
        }
        let c = 3.0 * j_integral / (2.0 * std::f64::consts::PI);
        assert!((c - 1.2194).abs() < 1e-4, "C = {c}");
        let mut errors = Vec::new();
        for n in [1, 2, 3, 4, 5, 6, 7, 8, 12, 16] {
            let (nodes, elements) = ball(Vector3::new(1.0, 2.0, 3.0), radius, n);
            let volumes: Vec<f64> = elements
                .iter()
                .map(|e| {
                    Hex8::new(&element_nodes(&nodes, e))
                        .unwrap_or_else(|err| panic!("n = {n}, element {e:?}: {err}"))
                        .volume()
                })
                .collect();
            assert!(volumes.iter().all(|&v| v > 0.0));
            // The smallest: element 0, the surface cell at the corner (−1, −1, −1),
            // or, for an odd n, the centre cell (a cube shrunk by 1/√3).
            let smallest = volumes.iter().cloned().fold(f64::INFINITY, f64::min);
            let centre = volumes[(n * n * n) / 2];
            let candidate = if n % 2 == 1 {
                volumes[0].min(centre)
            } else {
                volumes[0]
            };
            assert!(
                candidate <= smallest * (1.0 + 1e-12),
                "n = {n}: {volumes:?}"
            );
            let total: f64 = volumes.iter().sum();
            let error = (exact - total) / exact;
            eprintln!(
                "n = {n}: volume error {error:.6e}, C/n² = {:.6e}, smallest/largest element {:.4}",
                c / (n * n) as f64,
                smallest / volumes.iter().cloned().fold(0.0, f64::max)
            );
            errors.push((n, error));
        }
        // The O(n⁻⁴) rest: measured (C − n²·error) ≈ 1.1·C/n² from 4 to 16
        // divisions; 2·C/n² bounds it, and the error falls by 4 per doubling.
        for &(n, error) in &errors {
            // An inscribed polyhedron: always short of the sphere.
            assert!(error > 0.0, "n = {n}: {error}");
            let scaled = error * (n * n) as f64;
            if n >= 2 {
                assert!(
                    (scaled - c).abs() < 2.0 * c / (n * n) as f64,
                    "n = {n}: {error}"
                );
            }
        }
        let at = |n: usize| errors.iter().find(|e| e.0 == n).unwrap().1;
        let ratio = at(8) / at(16);
        assert!((ratio - 4.0).abs() < 0.1, "error(8)/error(16) = {ratio}");
    }

    #[test]
    fn zero_divisions_give_no_elements() {
        let (nodes, elements) = block(Vector3::zeros(), Vector3::new(1.0, 1.0, 1.0), [0, 1, 1]);
        assert_eq!(nodes.len(), 4);
        assert!(elements.is_empty());
    }
}
