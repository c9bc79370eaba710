//! The muscles whose every path point moves with θ alone (the arm's muscles: their
//! points are on the fixed upper arm or on the turning forearm), evaluated
//! together: the lengths, ∂l/∂θ and the law's parts of all of them in a few vector
//! loops, instead of muscle by muscle.
//!
//! A segment of such a path, d = x_{j+1} − x_j, is itself of the form
//! d(φ) = a + cos φ · b + sin φ · t (each end is foot + cos φ radial + sin φ tangent,
//! or fixed), so ∂d/∂θ = cos φ · t − sin φ · b. The segments of all the paths are
//! stored one after another, one array per coordinate of a, b and t; the loop over
//! them gives |d| and d·∂d/∂θ / |d|, which the paths then sum in order. The law's
//! parts follow, four muscles at a time (`elements/muscle/batch.rs`). Both loops
//! are compiled twice, for AVX2 (four segments or muscles per register) and for
//! the baseline, with the same operations in the same order: the same bits either
//! way.

use crate::fe::elements::muscle::batch::PartsBatch;
use crate::fe::elements::muscle::{LawConstants, MuscleParts};

use super::terms::Anchor;

/// The rigid paths (see the module doc).
#[derive(Clone, Debug, Default)]
pub(crate) struct RigidPaths {
    /// Per segment, per coordinate: d = a + c·b + s·t.
    a: [Vec<f64>; 3],
    b: [Vec<f64>; 3],
    t: [Vec<f64>; 3],
    /// Per segment at the last evaluation: |d| and d·∂d/∂θ / |d|.
    segment_length: Vec<f64>,
    segment_rate: Vec<f64>,
    /// Per path: the end of its segments (they follow each other) and its element.
    ends: Vec<usize>,
    elements: Vec<usize>,
    /// Per path at the last evaluation: ∂l/∂θ (l and dl/dt are in `law`).
    dl_dtheta: Vec<f64>,
    law: PartsBatch,
}

/// The a, b, t of an anchor (fixed: a = x, b = t = 0).
fn terms_of(anchor: &Anchor) -> [[f64; 3]; 3] {
    match anchor {
        Anchor::Fixed(x) => [[x[0], x[1], x[2]], [0.0; 3], [0.0; 3]],
        Anchor::Turning(p) => [
            [p.foot[0], p.foot[1], p.foot[2]],
            [p.radial[0], p.radial[1], p.radial[2]],
            [p.tangent[0], p.tangent[1], p.tangent[2]],
        ],
        Anchor::Free(_) => unreachable!("a rigid path has no free mass"),
    }
}

impl RigidPaths {
    /// The paths (element, anchors with no free mass, the muscle's law constants),
    /// in this order: path `p` of [`Self::length`] etc. is the `p`-th of them.
    pub(crate) fn new(paths: &[(usize, &[Anchor], LawConstants)]) -> RigidPaths {
        let mut r = RigidPaths::default();
        for (element, anchors, _) in paths {
            for pair in anchors.windows(2) {
                let (x0, x1) = (terms_of(&pair[0]), terms_of(&pair[1]));
                for i in 0..3 {
                    r.a[i].push(x1[0][i] - x0[0][i]);
                    r.b[i].push(x1[1][i] - x0[1][i]);
                    r.t[i].push(x1[2][i] - x0[2][i]);
                }
            }
            r.ends.push(r.a[0].len());
            r.elements.push(*element);
        }
        let segments = r.a[0].len();
        r.segment_length = vec![0.0; segments];
        r.segment_rate = vec![0.0; segments];
        r.dl_dtheta = vec![0.0; paths.len()];
        let constants: Vec<LawConstants> = paths.iter().map(|p| p.2).collect();
        r.law = PartsBatch::new(&constants);
        r
    }

    /// Path `p`'s ∂l/∂θ and law parts at the last [`Self::evaluate`].
    #[inline]
    pub(crate) fn dl_dtheta(&self, p: usize) -> f64 {
        self.dl_dtheta[p]
    }
    #[inline]
    pub(crate) fn parts(&self, p: usize) -> MuscleParts {
        self.law.parts(p)
    }

    /// Every path at (cos φ, sin φ) and joint rate θ̇; Err(element) of the first
    /// path with two consecutive points in one place (or not a number).
    pub(crate) fn evaluate(&mut self, c: f64, s: f64, rate: f64) -> Result<(), usize> {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the processor has AVX2 (checked on the line above).
                return unsafe { self.evaluate_avx2(c, s, rate) };
            }
        }
        self.kernel(c, s, rate)
    }

    /// [`Self::kernel`] compiled for AVX2 (without FMA, which would change the bits).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn evaluate_avx2(&mut self, c: f64, s: f64, rate: f64) -> Result<(), usize> {
        self.kernel(c, s, rate)
    }

    #[inline(always)]
    fn kernel(&mut self, c: f64, s: f64, rate: f64) -> Result<(), usize> {
        let n = self.segment_length.len();
        let [ax, ay, az] = &self.a;
        let [bx, by, bz] = &self.b;
        let [tx, ty, tz] = &self.t;
        let (ax, ay, az) = (&ax[..n], &ay[..n], &az[..n]);
        let (bx, by, bz) = (&bx[..n], &by[..n], &bz[..n]);
        let (tx, ty, tz) = (&tx[..n], &ty[..n], &tz[..n]);
        let length = &mut self.segment_length[..n];
        let rate_of = &mut self.segment_rate[..n];
        for j in 0..n {
            let (dx, dy, dz) = (
                ax[j] + bx[j] * c + tx[j] * s,
                ay[j] + by[j] * c + ty[j] * s,
                az[j] + bz[j] * c + tz[j] * s,
            );
            let (ddx, ddy, ddz) = (
                tx[j] * c - bx[j] * s,
                ty[j] * c - by[j] * s,
                tz[j] * c - bz[j] * s,
            );
            let len = (dx * dx + dy * dy + dz * dz).sqrt();
            length[j] = len;
            // A segment of zero length gives 0/0: NaN, caught per path below.
            rate_of[j] = (dx * ddx + dy * ddy + dz * ddz) / len;
        }
        let mut start = 0;
        for (p, &end) in self.ends.iter().enumerate() {
            let (mut l, mut dl) = (0.0, 0.0);
            let lengths = &self.segment_length[start..end];
            let rates = &self.segment_rate[start..start + lengths.len()];
            for j in 0..lengths.len() {
                l += lengths[j];
                dl += rates[j];
            }
            if !(l > 0.0 && dl.is_finite()) {
                return Err(self.elements[p]);
            }
            self.dl_dtheta[p] = dl;
            // Every point moves with θ alone: V = θ̇ ∂l/∂θ.
            self.law.set_state(p, l, rate * dl);
            start = end;
        }
        self.law.evaluate();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::super::terms::TurningPoint;
    use super::*;
    use crate::fe::elements::muscle::{muscle_parts, MuscleGeometry, MuscleMaterial};
    use nalgebra::Vector3;

    /// A path from a fixed point over two points on a body turning about z through
    /// the origin, evaluated against the positions rotated by hand.
    #[test]
    fn length_rate_and_parts_against_the_points_rotated_by_hand() {
        let axis = Vector3::z();
        let origin = Vector3::zeros();
        let fixed = Vector3::new(0.0, 0.3, 0.05);
        let on_body = [
            Vector3::new(0.05, 0.02, 0.0),
            Vector3::new(0.2, -0.01, 0.03),
        ];
        let path = [
            Anchor::Fixed(fixed),
            Anchor::Turning(TurningPoint::new(&on_body[0], &origin, &axis)),
            Anchor::Turning(TurningPoint::new(&on_body[1], &origin, &axis)),
        ];
        let g = MuscleGeometry {
            pcsa: 3e-4,
            l_opt: 0.3,
            c_sh: 0.5,
        };
        let constants = LawConstants::new(&g, &MuscleMaterial::table2_flexor());
        let mut r = RigidPaths::new(&[(7, &path, constants)]);
        for phi in [-0.4f64, 0.0, 0.3, 1.1] {
            let rate = 2.0;
            r.evaluate(phi.cos(), phi.sin(), rate).unwrap();
            // x(φ) by a rotation matrix about z; l and its derivative by central
            // differences of that (h = 1e-6 rad: error ~h² of l'' ≈ 1e-12).
            let at = |phi: f64| {
                let (s, c) = phi.sin_cos();
                let rot =
                    |p: &Vector3<f64>| Vector3::new(c * p.x - s * p.y, s * p.x + c * p.y, p.z);
                (rot(&on_body[0]) - fixed).norm() + (rot(&on_body[1]) - rot(&on_body[0])).norm()
            };
            let h = 1e-6;
            let l = at(phi);
            let dl = (at(phi + h) - at(phi - h)) / (2.0 * h);
            assert!((r.law.state(0).0 - l).abs() < 1e-15, "φ = {phi}");
            assert!((r.dl_dtheta(0) - dl).abs() < 1e-9, "φ = {phi}");
            let scalar = muscle_parts(r.law.state(0).0, rate * r.dl_dtheta(0), &constants);
            let batch = r.parts(0);
            assert!(
                (batch.f_l - scalar.f_l).abs() < 4.0 * f64::EPSILON,
                "φ = {phi}"
            );
            assert_eq!(batch.f_v, scalar.f_v);
            assert_eq!(batch.sigma_d, scalar.sigma_d);
        }
    }

    #[test]
    fn coincident_points_name_the_element() {
        let x = Vector3::new(0.1, 0.2, 0.3);
        let path = [Anchor::Fixed(x), Anchor::Fixed(x)];
        let g = MuscleGeometry {
            pcsa: 3e-4,
            l_opt: 0.3,
            c_sh: 0.5,
        };
        let constants = LawConstants::new(&g, &MuscleMaterial::table2_flexor());
        let ok = [Anchor::Fixed(x), Anchor::Fixed(Vector3::zeros())];
        let mut r = RigidPaths::new(&[(3, &ok, constants), (5, &path, constants)]);
        assert_eq!(r.evaluate(1.0, 0.0, 0.0), Err(5));
    }

    /// The geometry's AVX2 copy and its baseline give the same bits (where AVX2
    /// exists; the law's are compared in `batch.rs`).
    #[test]
    #[cfg(target_arch = "x86_64")]
    fn avx2_and_baseline_give_the_same_bits() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        let axis = Vector3::new(0.1, 0.2, 1.0).normalize();
        let origin = Vector3::new(0.01, -0.02, 0.0);
        let g = MuscleGeometry {
            pcsa: 3e-4,
            l_opt: 0.2,
            c_sh: 0.5,
        };
        let constants = LawConstants::new(&g, &MuscleMaterial::table2_flexor());
        // Thirteen paths of 2–4 points (not a multiple of the four lanes).
        let anchors: Vec<Vec<Anchor>> = (0..13)
            .map(|i| {
                let f = i as f64;
                let mut path = vec![Anchor::Fixed(Vector3::new(0.01 * f, 0.3, 0.02))];
                for j in 0..(1 + i % 3) {
                    let x = Vector3::new(0.05 + 0.04 * j as f64, 0.01 * f - 0.05, 0.01 * j as f64);
                    path.push(Anchor::Turning(TurningPoint::new(&x, &origin, &axis)));
                }
                path
            })
            .collect();
        let paths: Vec<(usize, &[Anchor], LawConstants)> = anchors
            .iter()
            .enumerate()
            .map(|(i, a)| (i, a.as_slice(), constants))
            .collect();
        let (mut wide, mut base) = (RigidPaths::new(&paths), RigidPaths::new(&paths));
        for phi in [-0.7f64, 0.2, 1.3] {
            let (s, c) = phi.sin_cos();
            // SAFETY: AVX2 checked above.
            unsafe { wide.evaluate_avx2(c, s, -3.0).unwrap() };
            base.kernel(c, s, -3.0).unwrap();
            for p in 0..paths.len() {
                assert_eq!(wide.law.state(p), base.law.state(p));
                assert_eq!(wide.dl_dtheta[p].to_bits(), base.dl_dtheta[p].to_bits());
                assert_eq!(wide.parts(p), base.parts(p));
            }
        }
    }
}
