//! The articular surfaces of the contact elbow, as faceted surfaces of nodes that
//! the caller slaves to bones: the humeral trochlea (a spool about the elbow axis,
//! its groove concave along the axis) and capitulum (a sphere centred on the axis),
//! the ulna's trochlear notch (the trochlea's parallel surface at the cartilage
//! thickness, over the notch's arc) and the radial head's dish (a spherical cap
//! concentric with the capitulum); and, for the flexion limit, the two fleshes
//! that meet in deep flexion: a band of the upper arm's anterior flesh and one of
//! the forearm's. Built in the forearm frame at θ0 (x along f,
//! lateral along n, anterior along a); the lower arm's pieces are placed by the caller.
//!
//! Facets run counter-clockwise seen from the side they face: the humerus's
//! outwards, the ulna's and radius's towards the humerus (docs/contact-elbow.md §2).

use nalgebra::Vector3;

use crate::arm::deformable::{Envelope, ForearmFrame};

type V3 = Vector3<f64>;

/// A grid of nodes and its quadrilateral facets (indices into `points`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Patch {
    pub points: Vec<V3>,
    pub facets: Vec<Vec<usize>>,
}

impl Patch {
    /// A grid of `rows` × `columns` points (row-major, `at(row, column)`), with
    /// facets whose first edge runs along a row and second along a column when
    /// `row_first`, the other way round otherwise.
    fn grid(
        rows: usize,
        columns: usize,
        at: impl Fn(usize, usize) -> V3,
        row_first: bool,
    ) -> Patch {
        let mut points = Vec::with_capacity(rows * columns);
        for i in 0..rows {
            for j in 0..columns {
                points.push(at(i, j));
            }
        }
        let id = |i: usize, j: usize| i * columns + j;
        let mut facets = Vec::new();
        for i in 0..rows - 1 {
            for j in 0..columns - 1 {
                facets.push(if row_first {
                    vec![id(i, j), id(i, j + 1), id(i + 1, j + 1), id(i + 1, j)]
                } else {
                    vec![id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]
                });
            }
        }
        Patch { points, facets }
    }
}

/// The unit vector at angle ψ in the flexion plane: f cos ψ + a sin ψ (ψ grows
/// with flexion).
pub fn in_plane(frame: &ForearmFrame, psi: f64) -> V3 {
    frame.forearm * psi.cos() + frame.anterior * psi.sin()
}

/// The trochlea's profile: its radius at axial position s from its centre, r(s) =
/// r₀ + R − √(R² − s²) (a groove of profile radius R between two ridges), and the
/// slope dr/ds.
fn trochlea_profile(r0: f64, groove: f64, s: f64) -> (f64, f64) {
    let root = (groove * groove - s * s).sqrt();
    (r0 + groove - root, s / root)
}

/// The trochlea's geometry.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spool {
    /// Its centre's lateral offset from the elbow axis point [m].
    pub lateral: f64,
    /// Radius at the groove's bottom [m].
    pub radius: f64,
    /// Width along the axis [m].
    pub width: f64,
    /// Profile radius of the groove [m] (> width/2).
    pub groove: f64,
}

/// The point at (s, ψ) of the spool's surface offset by `offset` along its outward
/// normal (0: the bone's surface).
pub fn spool_point(frame: &ForearmFrame, spool: &Spool, s: f64, psi: f64, offset: f64) -> V3 {
    let (r, slope) = trochlea_profile(spool.radius, spool.groove, s);
    let norm = (1.0 + slope * slope).sqrt();
    // The profile's outward normal in the (axial, radial) plane is (−r', 1)/√(1 + r'²).
    let s_off = s - offset * slope / norm;
    let r_off = r + offset / norm;
    frame.origin + frame.axis * (spool.lateral + s_off) + in_plane(frame, psi) * r_off
}

/// The humeral trochlea all round the axis: `around` × `across` facets, facing out.
pub fn trochlea(frame: &ForearmFrame, spool: &Spool, around: usize, across: usize) -> Patch {
    let tau = std::f64::consts::TAU;
    // A closed ring: the last column is the first.
    let mut p = Patch::grid(
        across + 1,
        around,
        |i, j| {
            let s = -0.5 * spool.width + spool.width * i as f64 / across as f64;
            spool_point(frame, spool, s, tau * j as f64 / around as f64, 0.0)
        },
        true,
    );
    for i in 0..across {
        let id = |i: usize, j: usize| i * around + j;
        p.facets.push(vec![
            id(i, around - 1),
            id(i, 0),
            id(i + 1, 0),
            id(i + 1, around - 1),
        ]);
    }
    p
}

/// The ulna's trochlear notch: the trochlea's parallel surface at `gap` (the
/// cartilage), over ψ ∈ [centre − arc/2, centre + arc/2], facing the axis.
pub fn notch(
    frame: &ForearmFrame,
    spool: &Spool,
    gap: f64,
    centre: f64,
    arc: f64,
    around: usize,
    across: usize,
) -> Patch {
    Patch::grid(
        across + 1,
        around + 1,
        |i, j| {
            let s = -0.5 * spool.width + spool.width * i as f64 / across as f64;
            let psi = centre - 0.5 * arc + arc * j as f64 / around as f64;
            spool_point(frame, spool, s, psi, gap)
        },
        false,
    )
}

/// A point of the sphere of radius `radius` centred on the axis at `lateral`, at
/// angle ψ in the flexion plane and latitude φ towards the lateral side.
pub fn sphere_point(frame: &ForearmFrame, lateral: f64, radius: f64, psi: f64, phi: f64) -> V3 {
    frame.origin
        + frame.axis * lateral
        + (in_plane(frame, psi) * phi.cos() + frame.axis * phi.sin()) * radius
}

/// The capitulum: the sphere's band ψ ∈ `psi`, φ ∈ [−φ_max, φ_max], facing out.
pub fn capitulum(
    frame: &ForearmFrame,
    lateral: f64,
    radius: f64,
    psi: [f64; 2],
    phi_max: f64,
    around: usize,
    across: usize,
) -> Patch {
    Patch::grid(
        across + 1,
        around + 1,
        |i, j| {
            let phi = -phi_max + 2.0 * phi_max * i as f64 / across as f64;
            let p = psi[0] + (psi[1] - psi[0]) * j as f64 / around as f64;
            sphere_point(frame, lateral, radius, p, phi)
        },
        true,
    )
}

/// The radial head's dish: a cap of the sphere of radius `radius` (the capitulum's
/// plus the cartilage) about `direction` from the capitulum's centre, of half-angle
/// `half_angle`, `divisions` × `divisions` facets, facing the centre.
pub fn dish(
    frame: &ForearmFrame,
    lateral: f64,
    radius: f64,
    direction: V3,
    half_angle: f64,
    divisions: usize,
) -> Patch {
    let d = direction.normalize();
    let e1 = (frame.axis - d * frame.axis.dot(&d)).normalize();
    let e2 = d.cross(&e1);
    let centre = frame.origin + frame.axis * lateral;
    let t = half_angle.tan();
    Patch::grid(
        divisions + 1,
        divisions + 1,
        |i, j| {
            let u = -t + 2.0 * t * i as f64 / divisions as f64;
            let v = -t + 2.0 * t * j as f64 / divisions as f64;
            centre + (d + e1 * u + e2 * v).normalize() * radius
        },
        true,
    )
}

/// The upper arm's anterior flesh: a band of the cylinder of radius `radius` about
/// the line through `origin` along the unit `humerus`, from `along[0]` to
/// `along[1]` on it, ±`half_angle` about the unit `anterior` (⟂ `humerus`),
/// `facets` = [along, around], facing out.
pub fn upper_arm_flesh(
    origin: V3,
    humerus: V3,
    anterior: V3,
    radius: f64,
    along: [f64; 2],
    half_angle: f64,
    facets: [usize; 2],
) -> Patch {
    let side = humerus.cross(&anterior);
    Patch::grid(
        facets[0] + 1,
        facets[1] + 1,
        |i, j| {
            let s = along[0] + (along[1] - along[0]) * i as f64 / facets[0] as f64;
            let phi = -half_angle + 2.0 * half_angle * j as f64 / facets[1] as f64;
            origin + humerus * s + (anterior * phi.cos() + side * phi.sin()) * radius
        },
        true,
    )
}

/// The forearm's anterior flesh: its skin (the `skin` envelope's elliptical
/// sections, in the θ0 posture) from `along[0]` to `along[1]` along the forearm
/// from the elbow axis, ±`half_angle` (the ellipse's parameter) about the anterior
/// direction, `facets` = [along, around], facing out.
pub fn forearm_flesh(
    skin: &Envelope,
    along: [f64; 2],
    half_angle: f64,
    facets: [usize; 2],
) -> Patch {
    let fr = &skin.frame;
    Patch::grid(
        facets[0] + 1,
        facets[1] + 1,
        |i, j| {
            let x = along[0] + (along[1] - along[0]) * i as f64 / facets[0] as f64;
            let phi = -half_angle + 2.0 * half_angle * j as f64 / facets[1] as f64;
            let (w, d) = skin.semi_axes(x);
            fr.line(x) + fr.axis * (w * phi.sin()) + fr.anterior * (d * phi.cos())
        },
        true,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::ArmModel;

    fn frame() -> ForearmFrame {
        ForearmFrame::new(&ArmModel::bundled().unwrap())
    }

    /// The unit normal of a quadrilateral facet (from its diagonals).
    fn normal(p: &Patch, f: &[usize]) -> V3 {
        let x = |k: usize| p.points[f[k]];
        (x(2) - x(0)).cross(&(x(3) - x(1))).normalize()
    }

    #[test]
    fn the_notch_lies_at_the_cartilage_gap_from_the_trochlea_and_both_face_each_other() {
        // A groove of profile radius R = 20 mm under a spool of r₀ = 10 mm: the
        // notch offset by h = 2 mm along the normal is at distance h from the
        // spool's true surface everywhere. Sampled: the distance from each notch
        // point to a fine sampling of the spool (0.05 mm in s, 0.01° in ψ) is h
        // within the sampling error; the trochlea's normals point away from the
        // axis and the notch's towards it.
        let fr = frame();
        let spool = Spool {
            lateral: 0.0,
            radius: 0.010,
            width: 0.020,
            groove: 0.020,
        };
        let h = 0.002;
        let n = notch(&fr, &spool, h, -0.8, 190f64.to_radians(), 12, 4);
        for (k, x) in n.points.iter().enumerate().step_by(7) {
            let mut best = f64::INFINITY;
            for i in 0..=400 {
                let s = -0.0105 + 0.021 * i as f64 / 400.0;
                if s.abs() >= spool.groove {
                    continue;
                }
                // The nearest ψ is the point's own angle about the axis.
                let d = x - fr.origin;
                let psi = d.dot(&fr.anterior).atan2(d.dot(&fr.forearm));
                best = best.min((x - spool_point(&fr, &spool, s, psi, 0.0)).norm());
            }
            assert!((best - h).abs() < 2e-6, "point {k}: {best}");
        }
        let t = trochlea(&fr, &spool, 24, 4);
        for f in &t.facets {
            let m: V3 = f.iter().map(|&i| t.points[i]).sum::<V3>() / 4.0;
            let radial = (m - fr.origin) - fr.axis * (m - fr.origin).dot(&fr.axis);
            assert!(normal(&t, f).dot(&radial) > 0.0);
        }
        for f in &n.facets {
            let m: V3 = f.iter().map(|&i| n.points[i]).sum::<V3>() / 4.0;
            let radial = (m - fr.origin) - fr.axis * (m - fr.origin).dot(&fr.axis);
            assert!(normal(&n, f).dot(&radial) < 0.0);
        }
        // 24 × 4 facets on the closed ring; the notch 12 × 4 on its arc.
        assert_eq!((t.facets.len(), n.facets.len()), (96, 48));
    }

    #[test]
    fn the_upper_arm_flesh_lies_on_its_cylinder_and_faces_out() {
        // Radius 40 mm about the z axis, 60–200 mm along it, ±60° about +x: every
        // point 40 mm from the axis, within the span, every facet facing away.
        let p = upper_arm_flesh(
            V3::zeros(),
            V3::z(),
            V3::x(),
            0.04,
            [0.06, 0.2],
            60f64.to_radians(),
            [4, 6],
        );
        for x in &p.points {
            assert!((x.xy().norm() - 0.04).abs() < 1e-15);
            assert!(x.z >= 0.06 - 1e-15 && x.z <= 0.2 + 1e-15);
            assert!(x.x >= 0.04 * 60f64.to_radians().cos() - 1e-15);
        }
        for f in &p.facets {
            let m: V3 = f.iter().map(|&i| p.points[i]).sum::<V3>() / 4.0;
            assert!(normal(&p, f).dot(&V3::new(m.x, m.y, 0.0)) > 0.0);
        }
        assert_eq!(p.facets.len(), 24);
    }

    #[test]
    fn the_forearm_flesh_lies_on_the_skin_and_faces_out() {
        // The deformable arm's default envelope: every point on the skin (its
        // level (ℓ/w)² + (α/d)² is 1), on the anterior side, within the span; every
        // facet facing away from the forearm's line.
        let arm = ArmModel::bundled().unwrap();
        let skin = crate::arm::deformable::forearm_envelope(
            &arm,
            &crate::arm::deformable::DeformableArmParams::default(),
        )
        .unwrap();
        let p = forearm_flesh(&skin, [0.02, 0.16], 60f64.to_radians(), [6, 4]);
        let fr = &skin.frame;
        for x in &p.points {
            assert!((skin.level(x) - 1.0).abs() < 1e-12, "{}", skin.level(x));
            assert!(fr.across(x).1 > 0.0);
            let s = fr.along(x);
            assert!((0.02 - 1e-12..=0.16 + 1e-12).contains(&s));
        }
        for f in &p.facets {
            let m: V3 = f.iter().map(|&i| p.points[i]).sum::<V3>() / 4.0;
            let out = m - fr.line(fr.along(&m));
            assert!(normal(&p, f).dot(&out) > 0.0);
        }
        assert_eq!(p.facets.len(), 24);
    }

    #[test]
    fn the_dish_is_concentric_with_the_capitulum_and_faces_it() {
        // Every dish point is radius + gap from the capitulum's centre; its facets
        // face the centre; the capitulum's face away from it.
        let fr = frame();
        let (lat, r, h) = (0.0176, 0.0116, 0.002);
        let d = dish(&fr, lat, r + h, fr.forearm, 40f64.to_radians(), 4);
        let centre = fr.origin + fr.axis * lat;
        for x in &d.points {
            assert!(((x - centre).norm() - (r + h)).abs() < 1e-15);
        }
        for f in &d.facets {
            let m: V3 = f.iter().map(|&i| d.points[i]).sum::<V3>() / 4.0;
            assert!(normal(&d, f).dot(&(m - centre)) < 0.0);
        }
        let c = capitulum(&fr, lat, r, [-2.0, 1.5], 0.8, 12, 4);
        for f in &c.facets {
            let m: V3 = f.iter().map(|&i| c.points[i]).sum::<V3>() / 4.0;
            assert!(normal(&c, f).dot(&(m - centre)) > 0.0);
        }
    }
}
