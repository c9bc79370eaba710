//! A co-rotational Euler–Bernoulli beam between two rigid cross-sections.
//!
//! The deformable bones are chains of rigid slices (rigid bodies: plane sections stay
//! plane, the beam-theory assumption made literal) joined by these elements. A beam
//! connects a point of body a to a point of body b and carries the bodies'
//! rotations as its end rotations. Its deformation is measured in a frame that
//! moves with it (co-rotational), so any rigid motion of the pair — translation or
//! rotation of any size — costs no energy, and the small deformations on top are
//! the linear Euler–Bernoulli ones:
//!
//! ```text
//! frame E = [e₁ e₂ e₃]: e₁ along the current chord x_b − x_a (length l); e₂, e₃ from
//!           the mean of the two end triads T = R·E₀, made orthogonal to e₁
//! θ_a, θ_b: the end rotations relative to E, θ = log(Eᵀ T) (small)
//! U = ½ EA/L (l − L)² + ½ GJ/L (θ_b1 − θ_a1)²
//!   + Σ_{k=2,3} EI_k/L (2θ_ak² + 2θ_bk² + 2θ_ak θ_bk)
//! ```
//!
//! The end moments m = ∂U/∂θ act on the bodies (−E m), the axial force N = EA(l − L)/L
//! along e₁, and the chord rotation that the bending moments imply gives the shear
//! forces ±(m_a + m_b) × e₁ / l. The six forces and moments are in equilibrium (zero
//! resultant, zero moment) in every configuration (tested). The coupling of the
//! torsion through the mean triad is dropped, as in the usual simplified
//! co-rotational beams; it is second order in the deformational rotations.

use nalgebra::{DMatrix, Matrix3, Rotation3, Vector3};

type V3 = Vector3<f64>;

/// Section and material of a beam (SI): E [Pa], G [Pa], A [m²], the second moments
/// I₂, I₃ about the section axes e₂, e₃ [m⁴] and the torsion constant J [m⁴].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BeamSection {
    pub young: f64,
    pub shear_modulus: f64,
    pub area: f64,
    pub i2: f64,
    pub i3: f64,
    pub torsion: f64,
}

impl BeamSection {
    /// The 12×12 stiffness of a space-frame Euler–Bernoulli element in its local axes
    /// (x along the beam; DOF order u, v, w, θx, θy, θz at a, then at b), as in
    /// Przemieniecki, *Theory of Matrix Structural Analysis*, eq. 5.115: what the
    /// co-rotational element reduces to for small motions (its unit test checks that),
    /// the reference the beam tests compare frequencies and step bounds with.
    pub fn linear_stiffness(&self, l: f64) -> DMatrix<f64> {
        let s = self;
        let mut k = DMatrix::zeros(12, 12);
        let (ea, gj) = (s.young * s.area / l, s.shear_modulus * s.torsion / l);
        let (ez, ey) = (s.young * s.i3, s.young * s.i2);
        let mut set = |i: usize, j: usize, v: f64| {
            k[(i, j)] = v;
            k[(j, i)] = v;
        };
        set(0, 0, ea);
        set(6, 6, ea);
        set(0, 6, -ea);
        set(3, 3, gj);
        set(9, 9, gj);
        set(3, 9, -gj);
        // Bending in the x–y plane (v, θz) with EI_z, and in the x–z plane (w, θy) with
        // EI_y, where the sign of the displacement–rotation coupling flips.
        for (ei, v, th, sign) in [(ez, 1, 5, 1.0), (ey, 2, 4, -1.0)] {
            let (a, b) = (12.0 * ei / l.powi(3), sign * 6.0 * ei / l.powi(2));
            let (c, d) = (4.0 * ei / l, 2.0 * ei / l);
            set(v, v, a);
            set(v + 6, v + 6, a);
            set(v, v + 6, -a);
            set(v, th, b);
            set(v, th + 6, b);
            set(v + 6, th, -b);
            set(v + 6, th + 6, -b);
            set(th, th, c);
            set(th + 6, th + 6, c);
            set(th, th + 6, d);
        }
        k
    }

    /// A circular tube of outer diameter `outer` and wall `wall` [m] of an isotropic
    /// material (E, ν): A = π/4 (D² − d²), I = π/64 (D⁴ − d⁴), J = 2I.
    pub fn tube(outer: f64, wall: f64, young: f64, poisson: f64) -> BeamSection {
        let inner = outer - 2.0 * wall;
        let pi = std::f64::consts::PI;
        let i = pi / 64.0 * (outer.powi(4) - inner.powi(4));
        BeamSection {
            young,
            shear_modulus: young / (2.0 * (1.0 + poisson)),
            area: pi / 4.0 * (outer * outer - inner * inner),
            i2: i,
            i3: i,
            torsion: 2.0 * i,
        }
    }
}

/// One end of a beam: where the beam's end point is, and how its body has turned
/// from the reference configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BeamEnd {
    pub position: V3,
    pub rotation: Rotation3<f64>,
}

/// What the beam does to its two bodies, and what it stores.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BeamResponse {
    /// Forces on the bodies at the beam's end points [N].
    pub force_a: V3,
    pub force_b: V3,
    /// Moments on the bodies [N m].
    pub moment_a: V3,
    pub moment_b: V3,
    /// Strain energy [J].
    pub energy: f64,
    /// Axial force, tension positive [N].
    pub axial_force: f64,
}

/// A beam element: its reference length and frame, and its section.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Beam {
    pub length: f64,
    /// Reference frame [e₁ e₂ e₃] (columns): e₁ from a to b.
    pub frame: Matrix3<f64>,
    pub section: BeamSection,
}

impl Beam {
    /// The beam from `a` to `b` in the reference configuration; `up` (not parallel to
    /// b − a) fixes the section axis e₂. `None` for coincident ends or a parallel `up`.
    pub fn new(a: V3, b: V3, up: V3, section: BeamSection) -> Option<Beam> {
        let d = b - a;
        let length = d.norm();
        let e1 = d.try_normalize(1e-12 * length.max(1e-300))?;
        let e3 = e1.cross(&up).try_normalize(1e-9)?;
        let e2 = e3.cross(&e1);
        Some(Beam {
            length,
            frame: Matrix3::from_columns(&[e1, e2, e3]),
            section,
        })
    }

    /// Stiffnesses that bound the element's frequencies, for the stable step: axial
    /// EA/L, transverse at one end with the other held (12 EI/L³), and rotational at
    /// one end (4 EI/L, or GJ/L if larger).
    pub fn stiffness_bounds(&self) -> (f64, f64, f64) {
        let s = &self.section;
        let l = self.length;
        let ei = s.young * s.i2.max(s.i3);
        (
            s.young * s.area / l,
            12.0 * ei / (l * l * l),
            (4.0 * ei / l).max(s.shear_modulus * s.torsion / l),
        )
    }

    /// Forces, moments and energy in the configuration (`a`, `b`).
    pub fn response(&self, a: &BeamEnd, b: &BeamEnd) -> BeamResponse {
        let s = &self.section;
        let big_l = self.length;
        let d = b.position - a.position;
        let l = d.norm();
        let e1 = d / l;
        // The end triads, and their mean second axis made orthogonal to the chord.
        let ta = a.rotation.matrix() * self.frame;
        let tb = b.rotation.matrix() * self.frame;
        let q = 0.5 * (ta.column(1) + tb.column(1));
        let e3 = e1.cross(&q).normalize();
        let e2 = e3.cross(&e1);
        let frame = Matrix3::from_columns(&[e1, e2, e3]);
        let local = |t: &Matrix3<f64>| rotation_vector(&(frame.transpose() * t));
        let (th_a, th_b) = (local(&ta), local(&tb));
        let axial = s.young * s.area / big_l * (l - big_l);
        let gj = s.shear_modulus * s.torsion / big_l;
        let twist = th_b.x - th_a.x;
        let bend = |ei: f64, x: f64, y: f64| {
            (
                ei / big_l * (4.0 * x + 2.0 * y),
                ei / big_l * (2.0 * x + 4.0 * y),
            )
        };
        let (ma2, mb2) = bend(s.young * s.i2, th_a.y, th_b.y);
        let (ma3, mb3) = bend(s.young * s.i3, th_a.z, th_b.z);
        // ∂U/∂θ in the local frame, then in space.
        let m_a = frame * V3::new(-gj * twist, ma2, ma3);
        let m_b = frame * V3::new(gj * twist, mb2, mb3);
        // Moving b across the chord turns it by e₁ × δd / l, which lowers both end
        // rotations by that much: ∂U/∂d = N e₁ − (m_a + m_b) × e₁ / l.
        let du_dd = e1 * axial - (m_a + m_b).cross(&e1) / l;
        let energy = 0.5 * axial * (l - big_l)
            + 0.5 * gj * twist * twist
            + s.young * s.i2 / big_l
                * (2.0 * th_a.y.powi(2) + 2.0 * th_b.y.powi(2) + 2.0 * th_a.y * th_b.y)
            + s.young * s.i3 / big_l
                * (2.0 * th_a.z.powi(2) + 2.0 * th_b.z.powi(2) + 2.0 * th_a.z * th_b.z);
        BeamResponse {
            force_a: du_dd,
            force_b: -du_dd,
            moment_a: -m_a,
            moment_b: -m_b,
            energy,
            axial_force: axial,
        }
    }
}

/// The rotation vector θ (axis × angle) of a rotation matrix, accurate for the small
/// angles of a beam's deformation: the angle from atan2(|w|, (tr R − 1)/2) with
/// w = vee(R − Rᵀ)/2 = sin φ · axis. (An angle from acos of the trace alone loses
/// half its digits near zero: 1e-8 rad of noise, which is a large bending moment.)
fn rotation_vector(r: &Matrix3<f64>) -> V3 {
    let w = 0.5
        * V3::new(
            r[(2, 1)] - r[(1, 2)],
            r[(0, 2)] - r[(2, 0)],
            r[(1, 0)] - r[(0, 1)],
        );
    let s = w.norm();
    let c = 0.5 * (r.trace() - 1.0);
    if s < 1e-300 {
        return w;
    }
    w * (s.atan2(c) / s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Unit;

    /// Cortical bone of the ulna's mid-shaft: a 13 mm tube with a 2.5 mm wall,
    /// E = 12.5 GPa, ν = 0.3 (VIVA+'s cortical bone).
    fn bone() -> BeamSection {
        BeamSection::tube(0.013, 0.0025, 12.5e9, 0.3)
    }

    fn beam() -> Beam {
        Beam::new(
            V3::new(0.01, -0.02, 0.03),
            V3::new(0.04, 0.0, 0.01),
            V3::new(0.0, 0.0, 1.0),
            bone(),
        )
        .unwrap()
    }

    fn rest_ends(b: &Beam, a0: V3) -> (BeamEnd, BeamEnd) {
        (
            BeamEnd {
                position: a0,
                rotation: Rotation3::identity(),
            },
            BeamEnd {
                position: a0 + b.frame.column(0) * b.length,
                rotation: Rotation3::identity(),
            },
        )
    }

    #[test]
    fn rotation_vectors_are_exact_from_tiny_to_large_angles() {
        for v in [
            V3::new(1e-9, -2e-9, 3e-10),
            V3::new(0.01, 0.02, -0.03),
            V3::new(1.0, -0.5, 0.25),
            V3::new(0.0, 2.9, 0.0),
        ] {
            let got = rotation_vector(Rotation3::from_scaled_axis(v).matrix());
            // Relative accuracy: the off-diagonal entries carry sin φ to round-off.
            assert!((got - v).norm() < 1e-10 * v.norm(), "{got} vs {v}");
        }
    }

    #[test]
    fn tube_section_is_the_textbook_one() {
        // D = 13 mm, d = 8 mm: A = π/4·(169 − 64) mm² = 82.47 mm²,
        // I = π/64·(28561 − 4096) mm⁴ = 1201.0 mm⁴, G = E/2.6.
        let s = bone();
        assert!((s.area - 82.467e-6).abs() < 1e-9, "{}", s.area);
        assert!((s.i2 - 1201.0e-12).abs() < 0.1e-12, "{}", s.i2);
        assert!((s.shear_modulus - 12.5e9 / 2.6).abs() < 1.0);
    }

    #[test]
    fn rigid_motion_of_any_size_costs_nothing() {
        let b = beam();
        let (a0, b0) = rest_ends(&b, V3::new(0.01, -0.02, 0.03));
        for (axis, angle, shift) in [
            (V3::new(1.0, 2.0, 3.0), 0.3, V3::new(0.1, 0.0, -0.2)),
            (V3::new(0.0, 0.0, 1.0), 2.5, V3::zeros()),
            (V3::new(-1.0, 0.4, 0.2), -3.0, V3::new(0.0, 1.0, 0.0)),
        ] {
            let r = Rotation3::from_axis_angle(&Unit::new_normalize(axis), angle);
            let moved = |e: &BeamEnd| BeamEnd {
                position: r * e.position + shift,
                rotation: r * e.rotation,
            };
            let resp = b.response(&moved(&a0), &moved(&b0));
            for v in [resp.force_a, resp.force_b, resp.moment_a, resp.moment_b] {
                assert!(v.norm() < 1e-6, "{v}");
            }
            assert!(resp.energy.abs() < 1e-12);
        }
    }

    #[test]
    fn forces_and_moments_are_in_equilibrium_in_any_configuration() {
        let b = beam();
        let (mut ea, mut eb) = rest_ends(&b, V3::new(0.01, -0.02, 0.03));
        let r = Rotation3::from_axis_angle(&Unit::new_normalize(V3::new(0.3, -1.0, 0.5)), 1.2);
        ea.rotation = r * Rotation3::from_scaled_axis(V3::new(0.01, -0.02, 0.015));
        eb.rotation = r * Rotation3::from_scaled_axis(V3::new(-0.02, 0.01, 0.03));
        eb.position += V3::new(0.0004, -0.0003, 0.0002);
        let resp = b.response(&ea, &eb);
        let resultant = resp.force_a + resp.force_b;
        let moment = resp.moment_a
            + resp.moment_b
            + ea.position.cross(&resp.force_a)
            + eb.position.cross(&resp.force_b);
        let scale = resp.force_a.norm() * b.length + resp.moment_a.norm();
        assert!(scale > 1.0, "the configuration is loaded");
        assert!(resultant.norm() < 1e-9 * resp.force_a.norm());
        assert!(moment.norm() < 1e-9 * scale, "{moment}");
    }

    #[test]
    fn small_deformations_have_the_textbook_stiffness() {
        // The tangent stiffness at rest, by central differences of the element's
        // forces in its own axes, against the textbook matrix. A beam with different
        // I₂ and I₃ so the two bending planes are told apart.
        let section = BeamSection {
            i3: 2.0 * bone().i2,
            ..bone()
        };
        let b = Beam::new(
            V3::zeros(),
            V3::new(0.026, 0.0, 0.0),
            V3::new(0.0, 1.0, 0.0),
            section,
        )
        .unwrap();
        let (a0, b0) = rest_ends(&b, V3::zeros());
        let forces = |q: &[f64; 12]| -> [f64; 12] {
            let ea = BeamEnd {
                position: a0.position + V3::new(q[0], q[1], q[2]),
                rotation: Rotation3::from_scaled_axis(V3::new(q[3], q[4], q[5])),
            };
            let eb = BeamEnd {
                position: b0.position + V3::new(q[6], q[7], q[8]),
                rotation: Rotation3::from_scaled_axis(V3::new(q[9], q[10], q[11])),
            };
            let r = b.response(&ea, &eb);
            // Internal forces are minus what the element does to the bodies.
            let v = [-r.force_a, -r.moment_a, -r.force_b, -r.moment_b];
            let mut out = [0.0; 12];
            for (k, x) in v.iter().enumerate() {
                out[3 * k..3 * k + 3].copy_from_slice(x.as_slice());
            }
            out
        };
        let expected = section.linear_stiffness(b.length);
        for j in 0..12 {
            // Translations by 1e-9 m, rotations by 1e-7 rad: both far inside the linear
            // range, and large enough against round-off.
            let h = if j % 6 < 3 { 1e-9 } else { 1e-7 };
            let mut plus = [0.0; 12];
            let mut minus = [0.0; 12];
            plus[j] = h;
            minus[j] = -h;
            let (fp, fm) = (forces(&plus), forces(&minus));
            for i in 0..12 {
                let got = (fp[i] - fm[i]) / (2.0 * h);
                let want = expected[(i, j)];
                let scale = expected[(i, i)].abs().max(expected[(j, j)].abs()).max(1.0);
                assert!(
                    (got - want).abs() < 1e-4 * scale,
                    "K[{i}][{j}] = {got}, textbook {want}"
                );
            }
        }
    }

    #[test]
    fn a_pure_end_moment_bends_the_beam_at_curvature_m_over_ei() {
        // End b turned by θ about e₃ with a held: the moments are (2, 4)·EI θ/L and the
        // shear 6 EI θ/L² (the textbook's fourth and sixth columns), in equilibrium.
        let b = Beam::new(
            V3::zeros(),
            V3::new(0.026, 0.0, 0.0),
            V3::new(0.0, 1.0, 0.0),
            bone(),
        )
        .unwrap();
        let (a0, mut b0) = rest_ends(&b, V3::zeros());
        let theta = 1e-4;
        b0.rotation = Rotation3::from_scaled_axis(V3::new(0.0, 0.0, theta));
        let r = b.response(&a0, &b0);
        let ei = 12.5e9 * bone().i3;
        let l = b.length;
        assert!((r.moment_b.z + 4.0 * ei * theta / l).abs() < 1e-6 * 4.0 * ei * theta / l);
        assert!((r.moment_a.z + 2.0 * ei * theta / l).abs() < 1e-6 * 2.0 * ei * theta / l);
        assert!(
            (r.force_b.y - 6.0 * ei * theta / (l * l)).abs() < 1e-6 * 6.0 * ei * theta / (l * l)
        );
        // The energy is ½ k θ² with k = 4EI/L.
        assert!((r.energy - 2.0 * ei / l * theta * theta).abs() < 1e-6 * r.energy);
    }
}
