//! Beams between rigid bodies at run time: the co-rotational Euler–Bernoulli
//! element of `elements/beam.rs` with each end fixed to a body, its forces and
//! moments applied to the bodies, and its stable step.
//!
//! Each step an end's position is its body's point (c + R r, r the body-frame offset
//! fixed at assembly) and its rotation the body's rotation since the start (the body
//! frame is the global frame at t = 0). The element's forces act at the end points
//! (so the body also takes (x − c) × F) and its moments act on the bodies directly;
//! both are elastic (category internal), so the work the bodies do on the beam is
//! its strain energy and the energy account closes without a separate term.
//!
//! **Stable step.** The beam is massless; its frequencies are those of the two
//! bodies on its stiffness. Its linear stiffness is exactly a sum of six rank-one
//! terms K = Σ kᵢ gᵢ gᵢᵀ over generalised strains sᵢ = gᵢ·q (q: the two ends'
//! translations and rotations): axial e₁·(δx_b − δx_a) with EA/L, twist
//! e₁·(δθ_b − δθ_a) with GJ/L, and in each bending plane k = 2, 3, with the end
//! rotations relative to the chord φ_a, φ_b, U = ½ (3EI/L)(φ_a + φ_b)² + ½ (EI/L)(φ_a − φ_b)²
//! (the element's 2φ_a² + 2φ_b² + 2φ_aφ_b, rewritten), where
//! φ_a + φ_b = e_k·(δθ_a + δθ_b) − 2 (e_k × e₁)·(δx_b − δx_a)/l and φ_a − φ_b = e_k·(δθ_a − δθ_b).
//! An axial force N adds the geometric stiffness |N|/l to each transverse
//! translation (taken with its absolute value: compression lowers frequencies).
//! With the bodies' mass matrix M (translation and inertia, the end offsets through
//! the wrench (g_f, g_m + r × g_f) on each body), ω_max² = λ_max(M⁻¹K) ≤ tr(M⁻¹K)
//! = Σ kᵢ gᵢᵀM⁻¹gᵢ, every eigenvalue being ≥ 0. A body joined by n beams lends
//! each of them 1/n of its mass and inertia (each beam takes n·gᵀM⁻¹g), so that the
//! element masses add up to the body's and the element eigenvalue theorem makes the
//! smallest beam step stable for the whole chain (a chain of rigid slices is the
//! use, and the two-body bound alone would be √2 too long for its alternating
//! mode). Δt = 2/sqrt(Σ kᵢ wᵢ) (`docs/fe-engine.md` §5). Fixed and prescribed
//! bodies take nothing (w = 0).

use nalgebra::{Rotation3, Vector3};

use crate::fe::elements::beam::{Beam, BeamEnd};
use crate::fe::energy::Category;
use crate::fe::forces::Forces;
use crate::fe::rigid::Body;
use crate::fe::step::StableStep;

type V3 = Vector3<f64>;

/// A beam between two rigid bodies at run time.
#[derive(Clone, Debug)]
pub struct BeamElement {
    /// Index in the model's element list.
    pub element: usize,
    pub bodies: [usize; 2],
    /// Body-frame offsets of the two ends from their bodies' centres of mass.
    pub offsets: [V3; 2],
    pub beam: Beam,
    /// How many beams each body carries (its mass is shared among them in the
    /// stable step).
    pub shares: [f64; 2],
    /// At the last force evaluation: strain energy [J] and axial force [N] (tension > 0).
    pub energy: f64,
    pub axial_force: f64,
}

impl BeamElement {
    /// The two ends at the bodies' current poses.
    pub(crate) fn ends(&self, bodies: &[Body]) -> [BeamEnd; 2] {
        [0, 1].map(|k| {
            let body = &bodies[self.bodies[k]];
            BeamEnd {
                position: body.point(&self.offsets[k]),
                rotation: Rotation3::from(body.orientation),
            }
        })
    }

    /// The stable step 2/ω with ω² = Σ kᵢ wᵢ (module doc) at the ends `ends`.
    pub(crate) fn stable_dt(&self, bodies: &[Body], ends: &[BeamEnd; 2], axial_force: f64) -> f64 {
        let s = &self.beam.section;
        let big_l = self.beam.length;
        let d = ends[1].position - ends[0].position;
        let l = d.norm();
        let e1 = d / l;
        // Any orthonormal pair across the chord: the sum over both bending planes of
        // k gᵀM⁻¹g with the larger EI for both does not depend on the pair.
        let e2 = e1
            .cross(&self.beam.frame.column(2))
            .try_normalize(1e-6)
            .unwrap_or_else(|| e1.cross(&self.beam.frame.column(1)).normalize());
        let e2 = e2.cross(&e1);
        let e3 = e1.cross(&e2);
        let (body_a, body_b) = (&bodies[self.bodies[0]], &bodies[self.bodies[1]]);
        let (ra, rb) = (
            ends[0].position - body_a.center,
            ends[1].position - body_b.center,
        );
        // gᵀM⁻¹g of a generalised strain with gradients (f, m) at each end.
        let w = |fa: V3, ma: V3, fb: V3, mb: V3| {
            self.shares[0] * body_a.inverse_mass_of_wrench(&fa, &(ma + ra.cross(&fa)))
                + self.shares[1] * body_b.inverse_mass_of_wrench(&fb, &(mb + rb.cross(&fb)))
        };
        let z = V3::zeros();
        let ei = s.young * s.i2.max(s.i3);
        let mut omega2 = s.young * s.area / big_l * w(-e1, z, e1, z)
            + s.shear_modulus * s.torsion / big_l * w(z, -e1, z, e1);
        for ek in [e2, e3] {
            let t = ek.cross(&e1) * (2.0 / l);
            omega2 += 3.0 * ei / big_l * w(t, ek, -t, ek);
            omega2 += ei / big_l * w(z, ek, z, -ek);
            omega2 += axial_force.abs() / l * w(-ek, z, ek, z);
        }
        if omega2 > 0.0 {
            2.0 / omega2.sqrt()
        } else {
            f64::INFINITY
        }
    }
}

/// Adds every beam's forces (at its end points) and moments to its two bodies as
/// internal (elastic) terms, keeps its strain energy and axial force, and limits
/// the stable step.
pub(crate) fn add_beam_forces(
    beams: &mut [BeamElement],
    bodies: &[Body],
    forces: &mut Forces,
    stable: &mut StableStep,
) {
    for beam in beams.iter_mut() {
        let ends = beam.ends(bodies);
        let r = beam.beam.response(&ends[0], &ends[1]);
        let [a, b] = beam.bodies;
        forces.apply_to_body(bodies, a, &ends[0].position, r.force_a, Category::Internal);
        forces.apply_to_body(bodies, b, &ends[1].position, r.force_b, Category::Internal);
        forces.body[a][Category::Internal as usize].moment += r.moment_a;
        forces.body[b][Category::Internal as usize].moment += r.moment_b;
        beam.energy = r.energy;
        beam.axial_force = r.axial_force;
        let dt = beam.stable_dt(bodies, &ends, r.axial_force);
        let element = beam.element;
        stable.limit(dt, || format!("elements[{element}] (beam)"));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::elements::beam::BeamSection;
    use crate::fe::rigid::Wrench;
    use crate::fe::test_models::{evaluate_term, free_body, free_nodes};
    use nalgebra::UnitQuaternion;

    #[test]
    fn a_turned_end_body_feels_the_end_moment_and_the_shear_about_its_centre() {
        // Body 0 centred at the origin, body 1 at (0.1, 0, 0); the beam runs from
        // (0.02, 0, 0) on body 0 to (0.07, 0, 0) on body 1 (L = 0.05 m). Body 1 turned
        // by θ = 1e-4 about z (about its own centre, so its end moves by
        // θ e_z × (−0.03, 0, 0) = (0, −3e-6, 0)). The element alone (beam.rs tests)
        // gives the end forces and moments; here each body must take its force, the
        // end moment, and (x_end − c) × F.
        let section = BeamSection::tube(0.013, 0.0025, 12.5e9, 0.3);
        let mut bodies = [
            free_body(V3::zeros(), 0.1, 1e-5),
            free_body(V3::new(0.1, 0.0, 0.0), 0.1, 1e-5),
        ];
        let (xa, xb) = (V3::new(0.02, 0.0, 0.0), V3::new(0.07, 0.0, 0.0));
        let beam = Beam::new(xa, xb, V3::y(), section).unwrap();
        let mut beams = [BeamElement {
            element: 3,
            bodies: [0, 1],
            offsets: [xa, xb - V3::new(0.1, 0.0, 0.0)],
            beam,
            shares: [1.0, 1.0],
            energy: 0.0,
            axial_force: 0.0,
        }];
        bodies[1].orientation = UnitQuaternion::from_scaled_axis(V3::new(0.0, 0.0, 1e-4));
        let ends = beams[0].ends(&bodies);
        // (To first order in θ: the second-order 0.03·θ²/2 = 1.5e-10 m along x remains.)
        assert!((ends[1].position - V3::new(0.07, -3e-6, 0.0)).norm() < 1e-9);
        let expected = beam.response(&ends[0], &ends[1]);
        let nodes = free_nodes(&[]);
        let (forces, stable) = evaluate_term(&nodes, &bodies, 0.0, |at, forces, stable| {
            add_beam_forces(&mut beams, at.bodies, forces, stable);
            Ok(())
        })
        .unwrap();
        let on = |b: usize| -> Wrench { forces.body[b][Category::Internal as usize] };
        let (wa, wb) = (on(0), on(1));
        assert_eq!(wa.force, expected.force_a);
        assert_eq!(wb.force, expected.force_b);
        let ma = expected.moment_a + (ends[0].position - bodies[0].center).cross(&expected.force_a);
        let mb = expected.moment_b + (ends[1].position - bodies[1].center).cross(&expected.force_b);
        assert!((wa.moment - ma).norm() < 1e-15 * ma.norm().max(1.0));
        assert!((wb.moment - mb).norm() < 1e-15 * mb.norm().max(1.0));
        assert!(wa.moment.norm() > 0.0 && wb.force.norm() > 0.0);
        // Nothing else is loaded; the energy is kept.
        assert_eq!(
            forces.body[0][Category::Damping as usize],
            Wrench::default()
        );
        assert!((beams[0].energy - expected.energy).abs() == 0.0 && expected.energy > 0.0);
        assert_eq!(stable.limiting.as_deref(), Some("elements[3] (beam)"));
        assert!(stable.dt > 0.0 && stable.dt.is_finite());
    }
}
