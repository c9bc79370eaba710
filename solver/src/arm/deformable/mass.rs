//! Mass properties: rigid parts combined by the parallel-axis theorem, hexahedra by
//! 2 × 2 × 2 Gauss quadrature.

use nalgebra::{Matrix3, Vector3};

use crate::fe::elements::hex8::{jacobian, shape_functions};

type V3 = Vector3<f64>;

/// Mass [kg], centre of mass [m] and inertia tensor about it [kg m²], global axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MassProperties {
    pub mass: f64,
    pub com: V3,
    pub inertia_about_com: Matrix3<f64>,
}

impl MassProperties {
    /// Moment of inertia about the line through `point` along the unit `direction`.
    pub fn about_axis(&self, point: &V3, direction: &V3) -> f64 {
        let d = self.com - point;
        direction.dot(&(self.inertia_about_com * direction))
            + self.mass * (d.norm_squared() - d.dot(direction).powi(2))
    }

    /// Distance of the centre of mass from the line through `point` along `direction`.
    pub fn distance_from_axis(&self, point: &V3, direction: &V3) -> f64 {
        let d = self.com - point;
        (d.norm_squared() - d.dot(direction).powi(2))
            .max(0.0)
            .sqrt()
    }
}

/// Sums masses, first and second moments about a fixed reference point (near the
/// parts, so that nothing cancels), and turns them into [`MassProperties`].
#[derive(Clone, Copy, Debug)]
pub struct MassSum {
    reference: V3,
    mass: f64,
    first: V3,
    /// Σ m d dᵀ plus the parts' own inertia written as second moments.
    second: Matrix3<f64>,
}

impl MassSum {
    pub fn new(reference: V3) -> MassSum {
        MassSum {
            reference,
            mass: 0.0,
            first: V3::zeros(),
            second: Matrix3::zeros(),
        }
    }

    pub fn add_point(&mut self, mass: f64, at: &V3) {
        let d = at - self.reference;
        self.mass += mass;
        self.first += d * mass;
        self.second += d * d.transpose() * mass;
    }

    /// A body with its inertia tensor about its own centre of mass. An inertia tensor
    /// I corresponds to the second moment S = tr(I)/2·1 − I.
    pub fn add_body(&mut self, mass: f64, com: &V3, inertia_about_com: &Matrix3<f64>) {
        self.add_point(mass, com);
        self.second += Matrix3::identity() * (0.5 * inertia_about_com.trace()) - inertia_about_com;
    }

    pub fn add(&mut self, p: &MassProperties) {
        self.add_body(p.mass, &p.com, &p.inertia_about_com);
    }

    /// One hexahedron of uniform density by 2 × 2 × 2 Gauss quadrature: a point mass
    /// ρ det J at each Gauss point (weights 1).
    pub fn add_hex(&mut self, nodes: &[V3; 8], density: f64) {
        let g = 1.0 / 3f64.sqrt();
        for a in [-g, g] {
            for b in [-g, g] {
                for c in [-g, g] {
                    let xi = V3::new(a, b, c);
                    let x: V3 = shape_functions(&xi)
                        .iter()
                        .zip(nodes)
                        .map(|(n, p)| p * *n)
                        .sum();
                    self.add_point(density * jacobian(nodes, &xi).determinant(), &x);
                }
            }
        }
    }

    pub fn finish(&self) -> MassProperties {
        let m = self.mass;
        let c = if m > 0.0 { self.first / m } else { V3::zeros() };
        // second moment about the centre of mass, then I = tr(S)·1 − S
        let s = self.second - c * c.transpose() * m;
        MassProperties {
            mass: m,
            com: self.reference + c,
            inertia_about_com: Matrix3::identity() * s.trace() - s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::mesh::{block, element_nodes};

    #[test]
    fn a_box_of_hexahedra_has_the_box_formulas() {
        // Box a × b × c = 0.3 × 0.2 × 0.1 at ρ = 1000: m = ρabc,
        // I_xx = m(b² + c²)/12 about its centre; about an edge line along z through the
        // origin corner, I = m(a² + b²)/3.
        let (a, b, c) = (0.3, 0.2, 0.1);
        let (nodes, elements) = block(V3::zeros(), V3::new(a, b, c), [3, 2, 2]);
        let mut sum = MassSum::new(V3::new(1.0, -2.0, 0.5));
        for e in &elements {
            sum.add_hex(&element_nodes(&nodes, e), 1000.0);
        }
        let p = sum.finish();
        let m = 1000.0 * a * b * c;
        assert!((p.mass - m).abs() < 1e-12);
        assert!((p.com - V3::new(a, b, c) / 2.0).norm() < 1e-14);
        let i = p.inertia_about_com;
        assert!((i[(0, 0)] - m * (b * b + c * c) / 12.0).abs() < 1e-12);
        assert!((i[(2, 2)] - m * (a * a + b * b) / 12.0).abs() < 1e-12);
        assert!(i[(0, 1)].abs() < 1e-12);
        let edge = p.about_axis(&V3::zeros(), &V3::new(0.0, 0.0, 1.0));
        assert!((edge - m * (a * a + b * b) / 3.0).abs() < 1e-12);
    }

    #[test]
    fn bodies_combine_by_the_parallel_axis_theorem() {
        // Two point-like bodies of 1 kg at ±0.1 on x: about the z axis 0.02 kg m²,
        // plus their own 0.001 each.
        let own = Matrix3::identity() * 0.001;
        let mut sum = MassSum::new(V3::zeros());
        sum.add_body(1.0, &V3::new(0.1, 0.0, 0.0), &own);
        sum.add_body(1.0, &V3::new(-0.1, 0.0, 0.0), &own);
        let p = sum.finish();
        assert!(p.com.norm() < 1e-15);
        let iz = p.about_axis(&V3::zeros(), &V3::new(0.0, 0.0, 1.0));
        assert!((iz - 0.022).abs() < 1e-15);
        let ix = p.about_axis(&V3::zeros(), &V3::new(1.0, 0.0, 0.0));
        assert!((ix - 0.002).abs() < 1e-15);
    }
}
