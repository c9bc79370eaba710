//! The soft-tissue envelope of the forearm, its structured hexahedral mesh, the
//! nodes tied to the bone slices and the tissue fraction of every element.
//!
//! **Envelope.** Elliptical cross-sections in the planes ⟂ the forearm axis f, from
//! x₀ (a little proximal of the olecranon) to the wrist plane x = L. The section's
//! centre follows the forearm line c → wrist (so it drifts laterally by the carrying
//! angle); its circumference is the elbow value up to the axis (x ≤ 0) and falls
//! linearly to the wrist value at L; its depth over width (a over n) likewise goes
//! from the elbow to the wrist aspect ratio. The medio-lateral width is the larger.
//!
//! **Mesh.** Each section is an n × n grid of the square [−1, 1]² mapped to the
//! ellipse by the elliptical-grid mapping (u, v) → (u√(1 − v²/2), v√(1 − u²/2)), which
//! maps the square's boundary onto the circle and has no degenerate centre (unlike a
//! polar grid). Its cost is at the square's four corners, where two boundary edges
//! meet at nearly 180°: the corner elements' scaled Jacobian is about sin of the arc a
//! boundary edge spans (reported by `quality.rs`). Node (i, j, k) is grid point u_i
//! along a (anterior), v_j along n (lateral), layer k along f, numbered
//! i + (n+1)(j + (n+1)k) like `fe::mesh::block`; a × n = f, so the standard hexahedron
//! order of `fe::elements::hex8` has positive volume.
//!
//! **Ties.** In every layer plane that crosses a bone, the bone's contour is the
//! circle of its slice's outer radius about the point where the plane cuts the slice's
//! axis; it lies inside the slice's cylinder cut by that plane (the cut of an oblique
//! cylinder is an ellipse containing that circle). Every node inside it is tied to the
//! slice; if fewer than three non-collinear nodes are, the nearest interior nodes are
//! moved radially onto the contour (just inside) and tied too. A tied node is thus
//! within the outer radius of its slice's axis segment: inside or on the bone.
//!
//! **Tissue fraction.** The share of an element's volume outside every slice cylinder,
//! sampled at 6 × 6 × 6 points weighted by the Jacobian: the element's tissue mass is
//! ρ·V·fraction, so tissue and bone never count the same volume twice. The element's
//! part is `InsideBone` when its centroid is in a bone, else `Tissue`.

use nalgebra::Vector3;

use super::bones::BoneSlice;
use super::frame::ForearmFrame;
use crate::fe::elements::hex8::{jacobian, shape_functions};
use crate::fe::mesh::block;

type V3 = Vector3<f64>;

/// Perimeter of an ellipse with semi-axes a, b (arithmetic–geometric mean; exact to
/// round-off): C = 2π (a² − Σ) / M(a, b), Σ = (a² − b²)/2 + Σ_{n≥1} 2^{n−1} c_n²,
/// c_{n+1} = (a_n − b_n)/2.
pub fn ellipse_perimeter(a: f64, b: f64) -> f64 {
    let (mut an, mut bn) = (a.max(b), a.min(b));
    let big = an;
    let mut sum = 0.5 * (an * an - bn * bn);
    let mut weight = 1.0;
    for _ in 0..64 {
        let c = 0.5 * (an - bn);
        if c <= 1e-17 * big {
            break;
        }
        (an, bn) = (0.5 * (an + bn), (an * bn).sqrt());
        sum += weight * c * c;
        weight *= 2.0;
    }
    2.0 * std::f64::consts::PI * (big * big - sum) / an
}

/// The elliptical-grid mapping of the square [−1, 1]² onto the unit disc.
pub fn square_to_disc(u: f64, v: f64) -> (f64, f64) {
    (
        u * (1.0 - 0.5 * v * v).sqrt(),
        v * (1.0 - 0.5 * u * u).sqrt(),
    )
}

/// The skin envelope (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Envelope {
    pub frame: ForearmFrame,
    /// First and last section along f [m] (x₀ < 0 < L).
    pub start: f64,
    pub end: f64,
    pub elbow_circumference: f64,
    pub wrist_circumference: f64,
    pub elbow_aspect_ratio: f64,
    pub wrist_aspect_ratio: f64,
}

impl Envelope {
    /// Position between elbow (0) and wrist (1) of a section, held at 0 proximal of
    /// the axis.
    fn taper(&self, x: f64) -> f64 {
        (x / self.frame.length).clamp(0.0, 1.0)
    }

    pub fn circumference(&self, x: f64) -> f64 {
        let t = self.taper(x);
        self.elbow_circumference * (1.0 - t) + self.wrist_circumference * t
    }

    pub fn aspect_ratio(&self, x: f64) -> f64 {
        let t = self.taper(x);
        self.elbow_aspect_ratio * (1.0 - t) + self.wrist_aspect_ratio * t
    }

    /// Semi-axes (half width along n, half depth along a) of the section at x [m].
    pub fn semi_axes(&self, x: f64) -> (f64, f64) {
        let q = self.aspect_ratio(x);
        let w = self.circumference(x) / ellipse_perimeter(1.0, q);
        (w, q * w)
    }

    /// (ℓ/w)² + (α/d)² of a point in its section: < 1 inside the skin.
    pub fn level(&self, p: &V3) -> f64 {
        let x = self.frame.along(p);
        let (w, d) = self.semi_axes(x);
        let off = p - self.frame.line(x);
        let (lat, ant) = (off.dot(&self.frame.axis), off.dot(&self.frame.anterior));
        (lat / w).powi(2) + (ant / d).powi(2)
    }
}

/// How the tissue nodes and hexahedra are numbered.
#[derive(Clone, Debug, PartialEq)]
pub struct TissueGrid {
    /// n: elements across the section each way.
    pub divisions: usize,
    /// The layer planes' coordinates along f [m], layers + 1 of them.
    pub layer_x: Vec<f64>,
}

impl TissueGrid {
    pub fn layers(&self) -> usize {
        self.layer_x.len() - 1
    }

    /// Node (i, j, k): i along a, j along n, k along f.
    pub fn node(&self, i: usize, j: usize, k: usize) -> usize {
        let m = self.divisions + 1;
        i + m * (j + m * k)
    }

    pub fn nodes_per_layer(&self) -> usize {
        (self.divisions + 1).pow(2)
    }

    /// Whether node (i, j) of a layer is on the skin.
    pub fn on_skin(&self, i: usize, j: usize) -> bool {
        i == 0 || j == 0 || i == self.divisions || j == self.divisions
    }
}

/// Whether a tissue element counts as tissue or as bone for the engine.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TissuePart {
    Tissue,
    /// Its centroid is inside a bone slice.
    InsideBone,
}

/// One tissue hexahedron.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TissueHex {
    /// Node indices in the `fe::elements::hex8` order.
    pub nodes: [usize; 8],
    pub part: TissuePart,
    /// Share of its volume outside every bone slice: the factor on the tissue density.
    pub tissue_fraction: f64,
}

/// Nodes and hexahedra of the envelope between its two end sections.
pub(crate) fn mesh_envelope(
    env: &Envelope,
    divisions: usize,
    layer_spacing: f64,
) -> (Vec<V3>, Vec<[usize; 8]>, TissueGrid) {
    let n = divisions;
    let layers = (((env.end - env.start) / layer_spacing).round() as usize).max(1);
    // the same arithmetic as `block`'s node positions below, to the last bit
    let layer_x: Vec<f64> = (0..=layers)
        .map(|k| env.start + (env.end - env.start) * (k as f64 * (1.0 / layers as f64)))
        .collect();
    let grid = TissueGrid {
        divisions: n,
        layer_x,
    };
    // The topology and numbering are `fe::mesh::block`'s on the box [−1, 1]² × [0, 1]:
    // its node (i, j, k) sits at (u_i, v_j, k/layers), which is mapped onto the section.
    let (unit, hexes) = block(
        V3::new(-1.0, -1.0, 0.0),
        V3::new(2.0, 2.0, 1.0),
        [n, n, layers],
    );
    let fr = &env.frame;
    let nodes = unit
        .iter()
        .map(|q| {
            let x = env.start + (env.end - env.start) * q.z;
            let (w, d) = env.semi_axes(x);
            let (ant, lat) = square_to_disc(q.x, q.y);
            fr.line(x) + fr.anterior * (d * ant) + fr.axis * (w * lat)
        })
        .collect();
    (nodes, hexes, grid)
}

/// Where a layer plane x = const cuts a slice's axis segment, if it does.
pub(crate) fn layer_cut(frame: &ForearmFrame, s: &BoneSlice, x: f64) -> Option<V3> {
    let (xa, xb) = (frame.along(&s.start), frame.along(&s.end));
    if (x - xa) * (x - xb) > 0.0 || xa == xb {
        return None;
    }
    let t = (x - xa) / (xb - xa);
    Some(s.start + (s.end - s.start) * t)
}

/// The slice of a bone chain cut by the plane x (the first one, at a shared end).
fn cut_slice(
    frame: &ForearmFrame,
    slices: &[BoneSlice],
    chain: &[usize],
    x: f64,
) -> Option<(usize, V3)> {
    chain
        .iter()
        .find_map(|&si| layer_cut(frame, &slices[si], x).map(|p| (si, p)))
}

/// Twice the largest triangle area spanned by the points: zero when all are collinear.
fn spread(points: &[V3]) -> f64 {
    let mut best: f64 = 0.0;
    for a in 0..points.len() {
        for b in a + 1..points.len() {
            for c in b + 1..points.len() {
                let area = (points[b] - points[a])
                    .cross(&(points[c] - points[a]))
                    .norm();
                best = best.max(area);
            }
        }
    }
    best
}

/// The minimum tied nodes per bone per layer.
pub const MIN_TIED_PER_LAYER: usize = 3;

/// Ties tissue nodes to the bone slices (see the module docs), moving the nearest
/// nodes onto a bone's contour where too few lie inside it. `chains` lists, per bone,
/// its slices' indices proximal to distal. Returns how many nodes were moved.
pub(crate) fn tie_nodes(
    frame: &ForearmFrame,
    grid: &TissueGrid,
    nodes: &mut [V3],
    slices: &mut [BoneSlice],
    chains: &[Vec<usize>],
) -> usize {
    let n = grid.divisions;
    let per_layer = grid.nodes_per_layer();
    let mut owner: Vec<Option<usize>> = vec![None; nodes.len()];
    let mut moved = 0;
    for (k, &x) in grid.layer_x.iter().enumerate() {
        let layer: Vec<usize> = (k * per_layer..(k + 1) * per_layer).collect();
        let cuts: Vec<(usize, V3)> = chains
            .iter()
            .filter_map(|chain| cut_slice(frame, slices, chain, x))
            .collect();
        // Inside: each node to the contour it is deepest in (ratio distance/radius).
        for &node in &layer {
            let best = cuts
                .iter()
                .map(|&(si, p)| (si, (nodes[node] - p).norm() / slices[si].outer_radius()))
                .filter(|&(_, ratio)| ratio <= 1.0)
                .min_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((si, _)) = best {
                owner[node] = Some(si);
            }
        }
        // Too few, or collinear: add the nearest free interior nodes, moved inside.
        for &(si, p) in &cuts {
            let r = slices[si].outer_radius();
            let mut tied: Vec<usize> = layer
                .iter()
                .copied()
                .filter(|&nd| owner[nd] == Some(si))
                .collect();
            let mut free: Vec<usize> = layer
                .iter()
                .copied()
                .filter(|&nd| {
                    let local = nd - k * per_layer;
                    owner[nd].is_none() && !grid.on_skin(local % (n + 1), local / (n + 1))
                })
                .collect();
            free.sort_by(|&a, &b| (nodes[a] - p).norm().total_cmp(&(nodes[b] - p).norm()));
            let mut next = free.into_iter();
            let spread_floor = 1e-3 * r * r;
            while tied.len() < MIN_TIED_PER_LAYER
                || spread(&tied.iter().map(|&t| nodes[t]).collect::<Vec<_>>()) < spread_floor
            {
                let Some(nd) = next.next() else { break };
                let d = nodes[nd] - p;
                if d.norm() > r {
                    // radially onto the contour, just inside it
                    nodes[nd] = p + d * (r * (1.0 - 1e-9) / d.norm());
                    moved += 1;
                }
                owner[nd] = Some(si);
                tied.push(nd);
            }
        }
    }
    for (node, o) in owner.iter().enumerate() {
        if let Some(si) = o {
            slices[*si].tied_nodes.push(node);
        }
    }
    moved
}

/// Sampling points per axis of an element for its tissue fraction.
const FRACTION_SAMPLES: usize = 6;

/// The tissue fraction and part of every element (see the module docs).
pub(crate) fn classify(
    frame: &ForearmFrame,
    nodes: &[V3],
    hexes: &[[usize; 8]],
    slices: &[BoneSlice],
) -> Vec<TissueHex> {
    // The slices' extents along f, to test only the slices near an element.
    let ranges: Vec<(f64, f64)> = slices
        .iter()
        .map(|s| {
            let (a, b) = (frame.along(&s.start), frame.along(&s.end));
            (a.min(b) - s.outer_radius(), a.max(b) + s.outer_radius())
        })
        .collect();
    let m = FRACTION_SAMPLES;
    let xi = |a: usize| -1.0 + (2 * a + 1) as f64 / m as f64;
    hexes
        .iter()
        .map(|h| {
            let x: [V3; 8] = h.map(|i| nodes[i]);
            let along: Vec<f64> = x.iter().map(|p| frame.along(p)).collect();
            let lo = along.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = along.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let near: Vec<&BoneSlice> = slices
                .iter()
                .zip(&ranges)
                .filter(|(_, r)| r.0 <= hi && r.1 >= lo)
                .map(|(s, _)| s)
                .collect();
            let in_bone = |p: &V3| near.iter().any(|s| s.cylinder_contains(p));
            let at =
                |e: &V3| -> V3 { shape_functions(e).iter().zip(&x).map(|(n, p)| p * *n).sum() };
            let (mut total, mut outside) = (0.0, 0.0);
            for a in 0..m {
                for b in 0..m {
                    for c in 0..m {
                        let e = V3::new(xi(a), xi(b), xi(c));
                        let w = jacobian(&x, &e).determinant();
                        total += w;
                        if !in_bone(&at(&e)) {
                            outside += w;
                        }
                    }
                }
            }
            let part = if in_bone(&at(&V3::zeros())) {
                TissuePart::InsideBone
            } else {
                TissuePart::Tissue
            };
            TissueHex {
                nodes: *h,
                part,
                tissue_fraction: outside / total,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ellipse_perimeter_matches_a_fine_quadrature() {
        // Independent: the arc-length integral ∫₀^{2π} √(a² sin²t + b² cos²t) dt by the
        // midpoint rule with 200 000 points (exponentially convergent for a periodic
        // integrand), and the circle's 2πa.
        for (a, b) in [(1.0, 1.0), (1.0, 0.7), (0.054, 0.041), (2.0, 0.3)] {
            let n = 200_000;
            let h = 2.0 * std::f64::consts::PI / n as f64;
            let q: f64 = (0..n)
                .map(|i| {
                    let t = (i as f64 + 0.5) * h;
                    ((a * t.sin()).powi(2) + (b * t.cos()).powi(2)).sqrt()
                })
                .sum::<f64>()
                * h;
            assert!(
                (ellipse_perimeter(a, b) - q).abs() < 1e-12 * q,
                "{a} {b}: {} vs {q}",
                ellipse_perimeter(a, b)
            );
            assert!((ellipse_perimeter(b, a) - q).abs() < 1e-12 * q);
        }
        assert!((ellipse_perimeter(0.3, 0.3) - 0.6 * std::f64::consts::PI).abs() < 1e-15);
    }

    #[test]
    fn the_grid_mapping_sends_the_square_boundary_to_the_circle() {
        for t in [-1.0, -0.6, 0.0, 0.3, 1.0] {
            for (u, v) in [(1.0, t), (-1.0, t), (t, 1.0), (t, -1.0)] {
                let (x, y) = square_to_disc(u, v);
                assert!((x * x + y * y - 1.0).abs() < 1e-15);
            }
        }
        let (x, y) = square_to_disc(0.0, 0.0);
        assert_eq!((x, y), (0.0, 0.0));
        // the centre is not degenerate: the map is the identity to first order there
        let (x, y) = square_to_disc(1e-4, 2e-4);
        assert!((x - 1e-4).abs() < 1e-11 && (y - 2e-4).abs() < 1e-11);
    }
}
