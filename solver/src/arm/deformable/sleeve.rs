//! The upper-arm sleeve: the flesh behind the elbow, continuous with the forearm's,
//! wrapped round the point of the elbow and up the back of the distal upper arm, its
//! far end fixed to the humerus (docs/deformable-arm.md §7). Flexion stretches it,
//! extension shortens it: the only way the flesh can resist a turn of the joint.
//!
//! **Construction** (in the 88° posture, in the flexion plane spanned by f and a):
//!
//! * The forearm's proximal section (layer 0, x = x₀ < 0) is the sleeve's first
//!   section. Only its posterior side takes part: the `sleeve_columns` element
//!   columns next to the posterior skin (grid rows i = 0 … columns, u ≤ −0.5 for the
//!   default 2 of 8). The anterior half faces the upper arm at 88° (the cubital
//!   fossa, where forearm and upper-arm flesh press on each other); meshing it would
//!   need contact between the two envelopes, which the engine does not have.
//! * That band is swept about the line L through the section's centre parallel to the
//!   elbow axis n, by the angle φ that turns the section's plane into the plane ⟂ the
//!   humerus direction h (h from the elbow axis to the shoulder centre, made ⟂ n):
//!   R(φ)a = t, t the unit part of f ⟂ h, so cos φ = t·a and sin φ = −t·f (about
//!   −88° at θ₀). The band goes from below the elbow round its point to behind it.
//!   An element's thickness along the sweep is its distance from L times the step
//!   angle: the columns near L (u > −0.5) would be slivers, which is why the band
//!   leaves a core round L out (the distal humerus and the joint).
//! * The swept end section is extruded along h by `sleeve_length`, in layers of about
//!   `layer_spacing`; its last section is fixed to the humerus (the upper arm's rigid
//!   body), as the muscles' origins are.
//!
//! Node (i, j, s) of the sleeve, s = 0 the forearm's section (shared nodes), s = 1 …
//! S the swept sections, S + 1 … S + E the extruded ones; new nodes are numbered
//! after the forearm's. The sleeve's flesh is the forearm's law and density; it is
//! upper-arm flesh, so it is not part of the lower arm's mass properties.

use nalgebra::{Rotation3, Unit, Vector3};

use super::mass::MassSum;
use super::params::invalid;
use super::tissue::{Envelope, TissueGrid};
use super::DeformableArmError;
use crate::fe::elements::hex8::{jacobian, shape_functions};

type V3 = Vector3<f64>;

/// The generated sleeve (global frame, θ0 posture).
#[derive(Clone, Debug)]
pub struct Sleeve {
    /// Positions of the sleeve's own nodes [m]: sleeve node k is tissue node
    /// `first_node + k`.
    pub nodes: Vec<V3>,
    /// The tissue node index of the sleeve's first own node (the forearm's node count).
    pub first_node: usize,
    /// Hexahedra over tissue node indices (forearm nodes below `first_node`), in the
    /// `fe::elements::hex8` order (positive volume).
    pub hexes: Vec<[usize; 8]>,
    /// The forearm nodes the sleeve starts from (its first section).
    pub shared_nodes: Vec<usize>,
    /// Its last section, fixed to the humerus (tissue node indices).
    pub fixed_nodes: Vec<usize>,
    /// The sweep angle φ about L [rad] (negative: from below the elbow to behind it).
    pub sweep_angle: f64,
    /// The humerus direction h (unit, ⟂ the elbow axis).
    pub humerus_direction: V3,
    /// Sections: swept (S) and extruded (E) after the shared one.
    pub swept_sections: usize,
    pub extruded_sections: usize,
}

/// What the sleeve is built from.
pub(crate) struct SleeveSpec {
    pub columns: usize,
    pub sweep_divisions: usize,
    pub length: f64,
    pub layer_spacing: f64,
    /// Elbow axis point to the shoulder centre (θ0) [m].
    pub to_shoulder: V3,
}

/// Builds the sleeve on the forearm mesh `nodes` (numbered by `grid`) of `env`.
pub(crate) fn build_sleeve(
    env: &Envelope,
    grid: &TissueGrid,
    nodes: &[V3],
    spec: &SleeveSpec,
) -> Result<Sleeve, DeformableArmError> {
    let n = grid.divisions;
    let cols = spec.columns;
    if cols == 0 || 2 * cols >= n {
        return Err(invalid(
            "sleeve_columns",
            format!(
                "{cols} must be at least 1 and less than half the {n} cross-section divisions \
                 (the band must leave a core round the sweep line)"
            ),
        ));
    }
    if spec.sweep_divisions == 0 {
        return Err(invalid("sleeve_sweep_divisions", "0 must be at least 1"));
    }
    let fr = &env.frame;
    let along_n = |v: V3| v - fr.axis * fr.axis.dot(&v);
    let h = along_n(spec.to_shoulder);
    if h.norm() < 1e-6 {
        return Err(DeformableArmError::Data(
            "the shoulder centre lies on the elbow axis: no humerus direction for the sleeve"
                .into(),
        ));
    }
    let h = h.normalize();
    let t = (fr.forearm - h * h.dot(&fr.forearm)).normalize();
    let phi = (-t.dot(&fr.forearm)).atan2(t.dot(&fr.anterior));
    let line_point = fr.line(env.start);
    let axis = Unit::new_normalize(fr.axis);

    let rows = cols + 1; // grid rows i = 0 … cols
    let per_section = rows * (n + 1);
    let swept = spec.sweep_divisions;
    let extruded = ((spec.length / spec.layer_spacing).round() as usize).max(1);
    let first_node = nodes.len();
    let section_node = |i: usize, j: usize, s: usize| -> usize {
        if s == 0 {
            grid.node(i, j, 0)
        } else {
            first_node + (s - 1) * per_section + i + rows * j
        }
    };
    let mut new_nodes = Vec::with_capacity((swept + extruded) * per_section);
    for s in 1..=swept + extruded {
        let turn = Rotation3::from_axis_angle(&axis, phi * (s.min(swept) as f64 / swept as f64));
        let rise = h * (spec.length * (s.saturating_sub(swept) as f64 / extruded as f64));
        for j in 0..=n {
            for i in 0..rows {
                let p = nodes[grid.node(i, j, 0)];
                new_nodes.push(line_point + turn * (p - line_point) + rise);
            }
        }
    }
    let position = |k: usize| {
        if k < first_node {
            nodes[k]
        } else {
            new_nodes[k - first_node]
        }
    };
    let mut hexes = Vec::with_capacity(cols * n * (swept + extruded));
    for s in 0..swept + extruded {
        for j in 0..n {
            for i in 0..cols {
                let q = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)];
                let lower = q.map(|(a, b)| section_node(a, b, s));
                let upper = q.map(|(a, b)| section_node(a, b, s + 1));
                let mut hex = [
                    lower[0], lower[1], lower[2], lower[3], upper[0], upper[1], upper[2], upper[3],
                ];
                // (a, n, along the sweep) is left-handed where the forearm's (a, n, f)
                // is right-handed: mirror the order in j to keep the volume positive.
                if centre_jacobian(&hex.map(position)) < 0.0 {
                    hex = [
                        hex[0], hex[3], hex[2], hex[1], hex[4], hex[7], hex[6], hex[5],
                    ];
                }
                if centre_jacobian(&hex.map(position)) <= 0.0 {
                    return Err(invalid(
                        "sleeve_sweep_divisions",
                        format!(
                            "sleeve element ({i}, {j}, {s}) has no positive volume: too coarse a sweep"
                        ),
                    ));
                }
                hexes.push(hex);
            }
        }
    }
    let shared_nodes = (0..=n)
        .flat_map(|j| (0..rows).map(move |i| (i, j)))
        .map(|(i, j)| section_node(i, j, 0))
        .collect();
    let fixed_nodes = (0..=n)
        .flat_map(|j| (0..rows).map(move |i| (i, j)))
        .map(|(i, j)| section_node(i, j, swept + extruded))
        .collect();
    Ok(Sleeve {
        nodes: new_nodes,
        first_node,
        hexes,
        shared_nodes,
        fixed_nodes,
        sweep_angle: phi,
        humerus_direction: h,
        swept_sections: swept,
        extruded_sections: extruded,
    })
}

fn centre_jacobian(x: &[V3; 8]) -> f64 {
    jacobian(x, &V3::zeros()).determinant()
}

impl Sleeve {
    /// A tissue node's position: the forearm's below `first_node`, else the sleeve's.
    pub fn position(&self, forearm: &[V3], k: usize) -> V3 {
        if k < self.first_node {
            forearm[k]
        } else {
            self.nodes[k - self.first_node]
        }
    }

    /// A hexahedron's node positions.
    pub fn hex_nodes(&self, forearm: &[V3], hex: &[usize; 8]) -> [V3; 8] {
        hex.map(|k| self.position(forearm, k))
    }

    /// The sleeve's mass [kg] at `density` (2 × 2 × 2 Gauss).
    pub fn mass(&self, forearm: &[V3], density: f64) -> f64 {
        let mut sum = MassSum::new(V3::zeros());
        for h in &self.hexes {
            sum.add_hex(&self.hex_nodes(forearm, h), density);
        }
        sum.finish().mass
    }

    /// The share of the sleeve's consistent mass that falls on the forearm's nodes
    /// (its first section), ∫ρ N_k dV for each shared node k (2 × 2 × 2 Gauss): what a
    /// row-sum lumping moves onto the forearm. Pairs (tissue node, mass [kg]).
    pub fn mass_on_shared_nodes(&self, forearm: &[V3], density: f64) -> Vec<(usize, f64)> {
        let g = 1.0 / 3f64.sqrt();
        let mut out: Vec<(usize, f64)> = self.shared_nodes.iter().map(|&k| (k, 0.0)).collect();
        for h in &self.hexes {
            let x = self.hex_nodes(forearm, h);
            for a in [-g, g] {
                for b in [-g, g] {
                    for c in [-g, g] {
                        let xi = V3::new(a, b, c);
                        let w = density * jacobian(&x, &xi).determinant();
                        for (corner, nk) in shape_functions(&xi).iter().enumerate() {
                            if let Some(slot) = out.iter_mut().find(|(k, _)| *k == h[corner]) {
                                slot.1 += w * nk;
                            }
                        }
                    }
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::deformable::{generate, DeformableArm, DeformableArmParams};
    use crate::arm::ArmModel;
    use crate::fe::elements::hex8::NATURAL_COORDINATES;

    fn bundled() -> (ArmModel, DeformableArm, DeformableArmParams) {
        let arm = ArmModel::bundled().unwrap();
        let p = DeformableArmParams::default();
        let lower = generate(&arm, &p).unwrap();
        (arm, lower, p)
    }

    /// L's point and direction, and the coordinate of a point along L.
    fn line(lower: &DeformableArm) -> (V3, V3) {
        (lower.frame.line(lower.envelope.start), lower.frame.axis)
    }

    fn distance_from(l: &(V3, V3), p: &V3) -> f64 {
        let d = p - l.0;
        (d - l.1 * l.1.dot(&d)).norm()
    }

    #[test]
    fn the_sleeve_is_the_posterior_band_swept_round_the_elbow_and_run_up_the_humerus() {
        let (arm, lower, p) = bundled();
        let sl = lower.sleeve.as_ref().expect("a sleeve by default");
        let n = lower.grid.divisions;
        let rows = p.sleeve_columns + 1;
        // Its first section is the forearm's proximal section, rows i = 0 … columns
        // (u_i = −1 + 2i/n ≤ −0.5: the posterior band).
        let band: Vec<usize> = (0..=n)
            .flat_map(|j| (0..rows).map(move |i| (i, j)))
            .map(|(i, j)| lower.grid.node(i, j, 0))
            .collect();
        assert_eq!(sl.shared_nodes, band);
        for &k in &band {
            assert!(
                lower
                    .frame
                    .anterior
                    .dot(&(lower.nodes[k] - lower.frame.line(lower.envelope.start)))
                    < 0.0
            );
        }
        // The sweep angle: the section plane ⟂ f turned into the plane ⟂ h turns by the
        // supplement of the angle between f and h (h from the axis to the shoulder,
        // ⟂ n), measured here directly from the landmarks.
        let to_shoulder = V3::from(arm.data().landmarks.shoulder_centre_m) - lower.frame.origin;
        let h = (to_shoulder - lower.frame.axis * lower.frame.axis.dot(&to_shoulder)).normalize();
        let f_to_h = lower.frame.forearm.dot(&h).acos();
        assert!((sl.sweep_angle.abs() - (std::f64::consts::PI - f_to_h)).abs() < 1e-12);
        assert!((80f64.to_radians()..95f64.to_radians()).contains(&sl.sweep_angle.abs()));
        // Swept sections: every node keeps its distance from L and its coordinate along
        // it (a rotation about L); the last swept section contains L and is ⟂ h.
        let l = line(&lower);
        let per = rows * (n + 1);
        for s in 1..=sl.swept_sections {
            for (q, &k0) in band.iter().enumerate() {
                let x0 = lower.nodes[k0];
                let x = sl.nodes[(s - 1) * per + q];
                assert!((distance_from(&l, &x) - distance_from(&l, &x0)).abs() < 1e-12);
                assert!((l.1.dot(&(x - x0))).abs() < 1e-12);
                if s == sl.swept_sections {
                    assert!(h.dot(&(x - l.0)).abs() < 1e-12, "{}", h.dot(&(x - l.0)));
                    // behind the humerus: on the side away from the forearm
                    assert!(lower.frame.forearm.dot(&(x - l.0)) < 0.0);
                }
            }
        }
        // Extruded sections: the far one is sleeve_length up h from the swept end, and
        // its nodes are the ones fixed to the humerus.
        let last_swept = (sl.swept_sections - 1) * per;
        let far = (sl.swept_sections + sl.extruded_sections - 1) * per;
        for q in 0..per {
            let rise = sl.nodes[far + q] - sl.nodes[last_swept + q];
            assert!((rise - h * p.sleeve_length).norm() < 1e-12);
            assert_eq!(sl.fixed_nodes[q], sl.first_node + far + q);
        }
        // No element is inverted anywhere, and none lies in the forearm's flesh.
        for hex in &sl.hexes {
            let x = sl.hex_nodes(&lower.nodes, hex);
            for c in NATURAL_COORDINATES {
                assert!(jacobian(&x, &V3::from(c)).determinant() > 0.0);
            }
            let centroid: V3 = x.iter().sum::<V3>() / 8.0;
            assert!(
                lower.frame.along(&centroid) < lower.envelope.start
                    || lower.envelope.level(&centroid) > 1.0
            );
        }
    }

    #[test]
    fn the_sleeve_weighs_what_its_first_section_swept_and_extruded_encloses() {
        // Independent of the hexahedra's 3-D quadrature: a planar section at distances
        // r from a line in its plane, turned about it by Δφ with straight edges, encloses
        // sin Δφ ∫ r dA (the trilinear map's Jacobian is r sin Δφ at every t: worked
        // out in the notes of docs/deformable-arm.md §7), and the extrusion of the
        // section by ℓ encloses A ℓ. So V = S sin(|φ|/S) ∫ r dA + A ℓ, with A and ∫ r dA
        // by 2-D Gauss over the section's bilinear quadrilaterals.
        let (_, lower, p) = bundled();
        let sl = lower.sleeve.as_ref().unwrap();
        let l = line(&lower);
        let (n, rows) = (lower.grid.divisions, p.sleeve_columns + 1);
        let (e1, e2) = (lower.frame.anterior, lower.frame.axis); // the section's plane
        let g = 1.0 / 3f64.sqrt();
        let (mut area, mut first_moment) = (0.0, 0.0);
        for j in 0..n {
            for i in 0..rows - 1 {
                let q = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)]
                    .map(|(a, b)| lower.nodes[lower.grid.node(a, b, 0)] - l.0);
                let uv = q.map(|x| (x.dot(&e1), x.dot(&e2)));
                for (s, t) in [(-g, -g), (g, -g), (g, g), (-g, g)] {
                    let nn = [
                        (1.0 - s) * (1.0 - t) / 4.0,
                        (1.0 + s) * (1.0 - t) / 4.0,
                        (1.0 + s) * (1.0 + t) / 4.0,
                        (1.0 - s) * (1.0 + t) / 4.0,
                    ];
                    let ds = [-(1.0 - t), 1.0 - t, 1.0 + t, -(1.0 + t)].map(|v| v / 4.0);
                    let dt = [-(1.0 - s), -(1.0 + s), 1.0 + s, 1.0 - s].map(|v| v / 4.0);
                    let (mut xs, mut ys, mut xt, mut yt, mut r) = (0.0, 0.0, 0.0, 0.0, 0.0);
                    for c in 0..4 {
                        xs += ds[c] * uv[c].0;
                        ys += ds[c] * uv[c].1;
                        xt += dt[c] * uv[c].0;
                        yt += dt[c] * uv[c].1;
                        r += nn[c] * uv[c].0;
                    }
                    let da = (xs * yt - xt * ys).abs();
                    area += da;
                    first_moment += r.abs() * da;
                }
            }
        }
        let steps = sl.swept_sections as f64;
        let volume =
            steps * (sl.sweep_angle.abs() / steps).sin() * first_moment + area * p.sleeve_length;
        let mass = sl.mass(&lower.nodes, lower.tissue_density);
        assert!(
            (mass / (lower.tissue_density * volume) - 1.0).abs() < 1e-9,
            "{mass} kg against {} kg",
            lower.tissue_density * volume
        );
        // What the first ring lumps onto the forearm is part of that mass.
        let on_forearm: f64 = sl
            .mass_on_shared_nodes(&lower.nodes, lower.tissue_density)
            .iter()
            .map(|(_, m)| m)
            .sum();
        assert!(on_forearm > 0.0 && on_forearm < mass / (steps + sl.extruded_sections as f64));
    }

    #[test]
    fn regression_the_sleeve_does_not_set_the_step_and_bad_sizes_name_their_parameter() {
        // A design choice checked (regression): 2 columns and 4 sweep sections keep the
        // sleeve's thinnest element no thinner than the forearm's.
        let (arm, lower, _) = bundled();
        let without = generate(
            &arm,
            &DeformableArmParams {
                sleeve_length: 0.0,
                ..DeformableArmParams::default()
            },
        )
        .unwrap();
        assert!(without.sleeve.is_none());
        let (a, b) = (lower.quality(), without.quality());
        assert_eq!(a.time_step_estimate, b.time_step_estimate);
        for (params, name) in [
            (
                DeformableArmParams {
                    sleeve_columns: 4,
                    ..DeformableArmParams::default()
                },
                "sleeve_columns",
            ),
            (
                DeformableArmParams {
                    sleeve_sweep_divisions: 0,
                    ..DeformableArmParams::default()
                },
                "sleeve_sweep_divisions",
            ),
            (
                DeformableArmParams {
                    sleeve_length: -0.01,
                    ..DeformableArmParams::default()
                },
                "sleeve_length",
            ),
        ] {
            let e = generate(&arm, &params).unwrap_err().to_string();
            assert!(e.contains(name), "{e}");
        }
    }
}
