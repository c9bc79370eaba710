//! The geometry of one node against one facet: the closest point of a triangle, a
//! quadrilateral as four triangles about its centroid, and the weights that carry
//! a force at the closest point to the facet's corners.
//!
//! A quadrilateral is split about its centroid rather than along a diagonal so that
//! the split favours no corner: a warped facet gives the same surface whichever
//! way its nodes are numbered round it.

use nalgebra::Vector3;

type V3 = Vector3<f64>;

/// The point of triangle (a, b, c) closest to `x`, as barycentric weights
/// (w_a, w_b, w_c ≥ 0, summing to 1), by the region tests of Ericson, *Real-Time
/// Collision Detection* (2005) §5.1.5. A degenerate triangle gives its first vertex.
pub fn closest_on_triangle(x: &V3, a: &V3, b: &V3, c: &V3) -> [f64; 3] {
    let ab = b - a;
    let ac = c - a;
    let ap = x - a;
    let d1 = ab.dot(&ap);
    let d2 = ac.dot(&ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return [1.0, 0.0, 0.0];
    }
    let bp = x - b;
    let d3 = ab.dot(&bp);
    let d4 = ac.dot(&bp);
    if d3 >= 0.0 && d4 <= d3 {
        return [0.0, 1.0, 0.0];
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return [1.0 - v, v, 0.0];
    }
    let cp = x - c;
    let d5 = ab.dot(&cp);
    let d6 = ac.dot(&cp);
    if d6 >= 0.0 && d5 <= d6 {
        return [0.0, 0.0, 1.0];
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return [1.0 - w, 0.0, w];
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return [0.0, 1.0 - w, w];
    }
    let denom = va + vb + vc;
    if denom.abs() < f64::MIN_POSITIVE {
        return [1.0, 0.0, 0.0];
    }
    let v = vb / denom;
    let w = vc / denom;
    [1.0 - v - w, v, w]
}

/// Where a node meets a facet: the closest point, the facet's unit normal there,
/// and the weights of the facet's corners (zero beyond its corner count).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Projection {
    pub point: V3,
    pub normal: V3,
    pub weights: [f64; 4],
    /// |x − point|.
    pub distance: f64,
    /// Bit c set: the point lies on the facet's outer edge from corner c to c + 1
    /// (a corner is on both of its edges).
    pub on_edges: u8,
}

/// The closest point of a facet with `corners` (3 or 4; the rest unused) to `x`.
/// Corners run counter-clockwise seen from the side the normal points to. A
/// quadrilateral is four triangles (corner i, corner i+1, centroid); the normal is
/// that of the triangle the point lies on. None for a facet of zero area.
pub fn project(x: &V3, corners: &[V3]) -> Option<Projection> {
    match corners.len() {
        3 => {
            let n = (corners[1] - corners[0]).cross(&(corners[2] - corners[0]));
            let normal = n.try_normalize(0.0)?;
            let w = closest_on_triangle(x, &corners[0], &corners[1], &corners[2]);
            let point = corners[0] * w[0] + corners[1] * w[1] + corners[2] * w[2];
            // Edge c runs from corner c to c + 1: the point is on it when the
            // corner opposite has no weight.
            let on_edges = (0..3).fold(0u8, |m, c| {
                if w[(c + 2) % 3] == 0.0 {
                    m | (1 << c)
                } else {
                    m
                }
            });
            Some(Projection {
                point,
                normal,
                weights: [w[0], w[1], w[2], 0.0],
                distance: (x - point).norm(),
                on_edges,
            })
        }
        4 => {
            let m = (corners[0] + corners[1] + corners[2] + corners[3]) * 0.25;
            let mut best: Option<Projection> = None;
            for i in 0..4 {
                let (a, b) = (corners[i], corners[(i + 1) % 4]);
                let Some(normal) = (b - a).cross(&(m - a)).try_normalize(0.0) else {
                    continue;
                };
                let w = closest_on_triangle(x, &a, &b, &m);
                let point = a * w[0] + b * w[1] + m * w[2];
                let distance = (x - point).norm();
                if best.is_none_or(|p| distance < p.distance) {
                    let mut weights = [0.25 * w[2]; 4];
                    weights[i] += w[0];
                    weights[(i + 1) % 4] += w[1];
                    // On the outer edge i when the centroid has no weight; at corner
                    // i (or i + 1) also on the edge before (after) it.
                    let mut on_edges = 0u8;
                    if w[2] == 0.0 {
                        on_edges |= 1 << i;
                        if w[1] == 0.0 {
                            on_edges |= 1 << ((i + 3) % 4);
                        }
                        if w[0] == 0.0 {
                            on_edges |= 1 << ((i + 1) % 4);
                        }
                    }
                    best = Some(Projection {
                        point,
                        normal,
                        weights,
                        distance,
                        on_edges,
                    });
                }
            }
            best
        }
        _ => None,
    }
}

/// The area of a facet (a quadrilateral as its four centroid triangles).
pub fn facet_area(corners: &[V3]) -> f64 {
    match corners.len() {
        3 => {
            0.5 * (corners[1] - corners[0])
                .cross(&(corners[2] - corners[0]))
                .norm()
        }
        4 => {
            let m = (corners[0] + corners[1] + corners[2] + corners[3]) * 0.25;
            (0..4)
                .map(|i| {
                    0.5 * (corners[(i + 1) % 4] - corners[i])
                        .cross(&(m - corners[i]))
                        .norm()
                })
                .sum()
        }
        _ => 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_closest_point_of_a_triangle_is_found_in_each_region() {
        // The unit right triangle in z = 0: a point above its inside projects
        // straight down; beyond a vertex, an edge, it clamps there.
        let (a, b, c) = (V3::zeros(), V3::x(), V3::y());
        let w = closest_on_triangle(&V3::new(0.25, 0.25, 1.0), &a, &b, &c);
        assert!((w[0] - 0.5).abs() < 1e-15 && (w[1] - 0.25).abs() < 1e-15);
        assert_eq!(
            closest_on_triangle(&V3::new(-1.0, -1.0, 0.0), &a, &b, &c),
            [1.0, 0.0, 0.0]
        );
        assert_eq!(
            closest_on_triangle(&V3::new(2.0, -0.5, 0.0), &a, &b, &c),
            [0.0, 1.0, 0.0]
        );
        // Beyond the hypotenuse at (1, 1): its midpoint (½, ½).
        let w = closest_on_triangle(&V3::new(1.0, 1.0, 0.3), &a, &b, &c);
        assert!((w[1] - 0.5).abs() < 1e-15 && (w[2] - 0.5).abs() < 1e-15);
        // Below the edge a–b at x = 0.3: (0.3, 0).
        let w = closest_on_triangle(&V3::new(0.3, -2.0, 0.0), &a, &b, &c);
        assert!((w[1] - 0.3).abs() < 1e-15 && w[2] == 0.0);
    }

    #[test]
    fn a_square_facet_projects_with_bilinear_weights_at_its_centre_and_corners() {
        // The unit square counter-clockwise seen from +z: its normal is +z; a point
        // above the centre has weights ¼ each; one below corner 2 takes corner 2
        // alone; (0.5, 0.25) lies in the triangle (corner 0, corner 1, centre) at
        // weights (¼, ¼, ½), which the centre shares out as ⅛ per corner:
        // (¼ + ⅛, ¼ + ⅛, ⅛, ⅛).
        let c = [V3::zeros(), V3::x(), V3::new(1.0, 1.0, 0.0), V3::y()];
        let p = project(&V3::new(0.5, 0.5, 0.2), &c).unwrap();
        assert_eq!(p.normal, V3::z());
        p.weights
            .iter()
            .for_each(|w| assert!((w - 0.25).abs() < 1e-15));
        assert!((p.distance - 0.2).abs() < 1e-15);
        assert_eq!(p.on_edges, 0);
        let p = project(&V3::new(1.0, 1.0, -0.1), &c).unwrap();
        assert!((p.weights[2] - 1.0).abs() < 1e-15);
        // Corner 2 is on edges 1 (corner 1 → 2) and 2 (corner 2 → 3); beside edge 0
        // (y < 0) the point is on it alone.
        assert_eq!(p.on_edges, 0b0110);
        assert_eq!(
            project(&V3::new(0.5, -1.0, 0.0), &c).unwrap().on_edges,
            0b0001
        );
        let p = project(&V3::new(0.5, 0.25, 0.0), &c).unwrap();
        let expected = [0.375, 0.375, 0.125, 0.125];
        for (w, e) in p.weights.iter().zip(expected) {
            assert!((w - e).abs() < 1e-15, "{:?}", p.weights);
        }
        assert!((facet_area(&c) - 1.0).abs() < 1e-15);
        // A line is no facet.
        assert!(project(&V3::zeros(), &[V3::zeros(), V3::x(), V3::x() * 2.0]).is_none());
    }
}
