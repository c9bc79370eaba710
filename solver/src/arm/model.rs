//! Kinematics of the rigid lower arm and the muscle-law evaluations built on it.

use std::path::Path;

use nalgebra::{Matrix3, Rotation3, Unit, Vector3};

use super::data::{ArmData, ArmError, Body, MuscleData, MuscleGroup};
use crate::fe::elements::muscle::{
    force_length, force_velocity_slope, max_velocity, parallel_elastic, MuscleMaterial,
};

/// Step of the central differences in θ [rad]. Lengths are ~0.1–0.4 m, so the
/// rounding error of L(θ ± h) is ~1e-16·0.4/1e-6 ≈ 4e-11 m per rad: negligible,
/// and the truncation error (h² L''' ~ 1e-12) too.
const DTHETA: f64 = 1e-6;

/// A validated arm, ready for kinematic queries. θ is the docs/model.md §2 elbow flexion angle
/// [rad]: 0 = full extension, flexion positive.
#[derive(Clone, Debug)]
pub struct ArmModel {
    data: ArmData,
    axis_point: Vector3<f64>,
    axis: Unit<Vector3<f64>>,
    theta0: f64,
}

/// Maximum isometric moment of one group at one angle [N m] (flexion positive, so
/// extensor values are negative). `active` is Σ σ_max·PCSA·f_L·r at full activation;
/// `passive` the parallel-elastic part of the same muscles (docs/model.md §3), which is not
/// part of the "maximum active moment" of docs/model.md §7.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GroupMoment {
    pub active: f64,
    pub passive: f64,
}

/// The capacities the controller's split needs (docs/model.md §4.3), at θ0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Capacities {
    /// θ0 [rad].
    pub theta0: f64,
    /// Summed maximum isometric (active) flexion moment at θ0 [N m], > 0.
    pub m_f: f64,
    /// Summed maximum isometric (active) extension moment at θ0 [N m], as a magnitude.
    pub m_e: f64,
    /// Extensor co-contraction share (input).
    pub c_e: f64,
    /// Balanced flexor share c_f = c_e·M_e/M_f (controller::balanced_flexor_cocontraction).
    pub c_f: f64,
}

/// Small-signal elbow response of one muscle group at given activation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GroupSmallSignal {
    /// Restoring stiffness −dM/dθ of the active force–length term [N m/rad].
    pub stiffness_active: f64,
    /// Restoring stiffness −dM/dθ of the parallel elastic term [N m/rad].
    pub stiffness_passive: f64,
    /// Damping when the group is stretched (eccentric f_V slope (C_mvl − 1)/C_leng):
    /// Σ a·F_max·f_L·r²·f_V'(0⁺)/V_max [N m s/rad].
    pub damping_stretched: f64,
    /// Damping when the group shortens (concentric slope 1 + 1/C_short) [N m s/rad].
    pub damping_shortening: f64,
    /// Parallel damping Σ D/l_opt·PCSA·r², in both directions [N m s/rad].
    pub damping_parallel: f64,
}

/// Small-signal response of the elbow at one angle and pair of activations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SmallSignal {
    pub theta: f64,
    pub flexor_activation: f64,
    pub extensor_activation: f64,
    /// Static muscle moment at θ (active + passive, both groups) [N m].
    pub moment: f64,
    pub flexor: GroupSmallSignal,
    pub extensor: GroupSmallSignal,
    /// Total restoring stiffness [N m/rad].
    pub stiffness: f64,
    /// Total damping for a slow flexing motion (flexors shorten, extensors stretched).
    pub damping_flexing: f64,
    /// Total damping for a slow extending motion (flexors stretched, extensors shorten).
    pub damping_extending: f64,
}

fn v3(a: [f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

impl ArmModel {
    /// Validates data built or edited in code; `origin` names it in errors.
    pub fn from_data(data: ArmData, origin: &str) -> Result<ArmModel, ArmError> {
        data.validate(origin)?;
        Ok(ArmModel::wrap(data))
    }

    /// Wraps data that has been validated.
    fn wrap(data: ArmData) -> ArmModel {
        let axis_point = v3(data.elbow_axis.point_m);
        let axis = Unit::new_normalize(v3(data.elbow_axis.direction));
        let theta0 = data.reference_flexion_deg.to_radians();
        ArmModel {
            data,
            axis_point,
            axis,
            theta0,
        }
    }

    /// Parses and validates JSON text; `origin` names it in errors.
    pub fn from_json(text: &str, origin: &str) -> Result<ArmModel, ArmError> {
        ArmData::from_json(text, origin).map(ArmModel::wrap)
    }

    /// Parses and validates a file's bytes; `origin` names it in errors.
    pub fn from_json_bytes(bytes: &[u8], origin: &str) -> Result<ArmModel, ArmError> {
        ArmData::from_json_bytes(bytes, origin).map(ArmModel::wrap)
    }

    /// Loads and validates a file.
    pub fn load(path: impl AsRef<Path>) -> Result<ArmModel, ArmError> {
        ArmData::load(path.as_ref()).map(ArmModel::wrap)
    }

    /// The arm of `solver/data/arm.json`, embedded at compile time.
    pub fn bundled() -> Result<ArmModel, ArmError> {
        ArmModel::from_json(
            include_str!("../../data/arm.json"),
            "solver/data/arm.json (bundled)",
        )
    }

    pub fn data(&self) -> &ArmData {
        &self.data
    }

    /// θ0 [rad], the angle at which lower-arm points are given (88°).
    pub fn theta0(&self) -> f64 {
        self.theta0
    }

    /// Elbow axis: a point on it and the unit direction about which a right-handed
    /// rotation flexes.
    pub fn axis(&self) -> (Vector3<f64>, Vector3<f64>) {
        (self.axis_point, self.axis.into_inner())
    }

    pub fn muscles(&self) -> &[MuscleData] {
        &self.data.muscles
    }

    pub fn muscle_index(&self, name: &str) -> Option<usize> {
        self.data.muscles.iter().position(|m| m.name == name)
    }

    pub fn material(&self, group: MuscleGroup) -> &MuscleMaterial {
        match group {
            MuscleGroup::Flexor => &self.data.muscle_material.flexor,
            MuscleGroup::Extensor => &self.data.muscle_material.extensor,
        }
    }

    /// Rotation of the lower arm from θ0 to θ: about the elbow axis by θ − θ0.
    pub fn lower_arm_rotation(&self, theta: f64) -> Rotation3<f64> {
        Rotation3::from_axis_angle(&self.axis, theta - self.theta0)
    }

    /// Position at flexion θ of a lower-arm point given at θ0:
    /// p(θ) = c + R(n, θ − θ0)(p0 − c).
    pub fn lower_arm_point(&self, p0: &Vector3<f64>, theta: f64) -> Vector3<f64> {
        self.axis_point + self.lower_arm_rotation(theta) * (p0 - self.axis_point)
    }

    /// The docs/model.md §2 flexion angle of a configuration: the angle between the humerus
    /// axis (shoulder → elbow) and the forearm axis (elbow → wrist), both projected
    /// onto the flexion plane (⟂ the axis) so that it changes one-to-one with the
    /// rotation and excludes the carrying angle; flexion positive.
    pub fn flexion_angle_of(
        &self,
        shoulder: &Vector3<f64>,
        elbow: &Vector3<f64>,
        wrist: &Vector3<f64>,
    ) -> f64 {
        let n = self.axis.into_inner();
        let h = elbow - shoulder;
        let f = wrist - elbow;
        let hp = h - n * n.dot(&h);
        let fp = f - n * n.dot(&f);
        n.dot(&hp.cross(&fp)).atan2(hp.dot(&fp))
    }

    /// θ measured from the landmarks after rotating the lower arm to `theta`
    /// (equals `theta` when the data's θ0 is consistent with its landmarks).
    pub fn measured_flexion(&self, theta: f64) -> f64 {
        let l = &self.data.landmarks;
        let wrist = self.lower_arm_point(&v3(l.wrist_centre_m), theta);
        self.flexion_angle_of(&v3(l.shoulder_centre_m), &self.axis_point, &wrist)
    }

    /// Global positions of a muscle's path points at θ. Muscles are addressed by their
    /// index in [`ArmModel::muscles`] (see [`ArmModel::muscle_index`]); an index out of
    /// range is a programming error and panics, here and in the functions built on it.
    pub fn path_points(&self, muscle: usize, theta: f64) -> Vec<Vector3<f64>> {
        let r = self.lower_arm_rotation(theta);
        self.data.muscles[muscle]
            .points()
            .map(|p| match p.body {
                Body::UpperArm => v3(p.position_m),
                Body::LowerArm => self.axis_point + r * (v3(p.position_m) - self.axis_point),
            })
            .collect()
    }

    /// Element length at θ: the polyline through origin, via points, insertion (docs/model.md §3).
    pub fn muscle_length(&self, muscle: usize, theta: f64) -> f64 {
        self.path_points(muscle, theta)
            .windows(2)
            .map(|w| (w[1] - w[0]).norm())
            .sum()
    }

    /// Moment arm r(θ) = −dL/dθ [m] (central difference): positive for a muscle that
    /// flexes (shortens with flexion), negative for an extensor.
    pub fn moment_arm(&self, muscle: usize, theta: f64) -> f64 {
        -(self.muscle_length(muscle, theta + DTHETA) - self.muscle_length(muscle, theta - DTHETA))
            / (2.0 * DTHETA)
    }

    /// Maximum isometric moment of a group at θ (full activation, v = 0):
    /// Σ σ_max·PCSA·f_L(L(θ))·r(θ), and the passive parallel-elastic part.
    pub fn isometric_moment(&self, group: MuscleGroup, theta: f64) -> GroupMoment {
        let (k, a_f, a_e) = match group {
            MuscleGroup::Flexor => (0, 1.0, 0.0),
            MuscleGroup::Extensor => (1, 0.0, 1.0),
        };
        let (active, passive) = self.static_moment(theta, a_f, a_e)[k];
        GroupMoment { active, passive }
    }

    /// M_f, M_e at θ0 and the balanced flexor co-contraction for extensor share `c_e`
    /// (docs/model.md §4.3), computed by the controller crate's own function.
    pub fn capacities(&self, c_e: f64) -> Capacities {
        let m_f = self
            .isometric_moment(MuscleGroup::Flexor, self.theta0)
            .active;
        let m_e = -self
            .isometric_moment(MuscleGroup::Extensor, self.theta0)
            .active;
        let c_f = controller::balanced_flexor_cocontraction(c_e, m_f, m_e);
        Capacities {
            theta0: self.theta0,
            m_f,
            m_e,
            c_e,
            c_f,
        }
    }

    /// Moment of inertia of the lower arm about the elbow axis [kg m²]:
    /// n·I_com·n + m·d⊥² (parallel-axis theorem), plus the hand point mass if asked.
    pub fn lower_arm_inertia(&self, with_hand_mass: bool) -> f64 {
        let la = &self.data.lower_arm;
        let n = self.axis.into_inner();
        let i = Matrix3::from_fn(|r, c| la.inertia_about_com_kgm2[r][c]);
        let perp2 = |p: [f64; 3]| {
            let d = v3(p) - self.axis_point;
            (d - n * n.dot(&d)).norm_squared()
        };
        let mut total = n.dot(&(i * n)) + la.mass_kg * perp2(la.com_m);
        if with_hand_mass {
            total += la.hand_mass.mass_kg * perp2(la.hand_mass.position_m);
        }
        total
    }

    /// Static muscle moment at θ for activations (a_f, a_e), split per group into
    /// (active, passive) [N m].
    fn static_moment(&self, theta: f64, a_f: f64, a_e: f64) -> [(f64, f64); 2] {
        let mut out = [(0.0, 0.0); 2];
        for (i, mu) in self.data.muscles.iter().enumerate() {
            let (k, a) = match mu.group {
                MuscleGroup::Flexor => (0, a_f),
                MuscleGroup::Extensor => (1, a_e),
            };
            let m = self.material(mu.group);
            let l = self.muscle_length(i, theta);
            let r = self.moment_arm(i, theta);
            out[k].0 += a * m.sigma_max * mu.pcsa_m2 * force_length(l, mu.l_opt_m, mu.c_sh) * r;
            out[k].1 += parallel_elastic(l, mu.l_opt_m, m) * mu.pcsa_m2 * r;
        }
        out
    }

    /// Small-signal stiffness and damping of the elbow at θ with activations (a_f, a_e)
    /// (docs/model.md §4 note). Stiffness is −dM/dθ of the active force–length and passive
    /// terms (central difference, activation held). Damping linearises f_V about v = 0
    /// for a slow motion: a muscle of moment arm r lengthens at V = −r·θ̇, so its
    /// moment changes by −a·F_max·f_L·r²·f_V'/V_max per unit θ̇, with the eccentric
    /// slope for the stretched group and the concentric slope for the other; the
    /// parallel damping adds D/l_opt·PCSA·r² to both. Unlike the estimate in docs/model.md §4 this
    /// keeps f_L (≈ 1 near θ0). Valid only for motions slow enough to stay on the
    /// linear part of the eccentric branch (v ≪ C_leng, i.e. mm/s).
    pub fn small_signal(&self, theta: f64, a_f: f64, a_e: f64) -> SmallSignal {
        // A coarser step than DTHETA: the moment is a difference quotient already. Where a
        // parallel element switches on (l = l_opt exactly) this is the mean of the
        // one-sided slopes.
        let h = 1e-4;
        let plus = self.static_moment(theta + h, a_f, a_e);
        let minus = self.static_moment(theta - h, a_f, a_e);
        let here = self.static_moment(theta, a_f, a_e);
        let mut groups = [GroupSmallSignal {
            stiffness_active: 0.0,
            stiffness_passive: 0.0,
            damping_stretched: 0.0,
            damping_shortening: 0.0,
            damping_parallel: 0.0,
        }; 2];
        for k in 0..2 {
            groups[k].stiffness_active = -(plus[k].0 - minus[k].0) / (2.0 * h);
            groups[k].stiffness_passive = -(plus[k].1 - minus[k].1) / (2.0 * h);
        }
        for (i, mu) in self.data.muscles.iter().enumerate() {
            let (k, a) = match mu.group {
                MuscleGroup::Flexor => (0, a_f),
                MuscleGroup::Extensor => (1, a_e),
            };
            let m = self.material(mu.group);
            let l = self.muscle_length(i, theta);
            let r = self.moment_arm(i, theta);
            let vmax = max_velocity(mu.l_opt_m, m);
            let base =
                a * m.sigma_max * mu.pcsa_m2 * force_length(l, mu.l_opt_m, mu.c_sh) * r * r / vmax;
            // f_V' just above 0 is the eccentric slope (C_mvl − 1)/C_leng; at 0 the
            // function returns the concentric branch's slope 1 + 1/C_short.
            groups[k].damping_stretched += base * force_velocity_slope(f64::MIN_POSITIVE, m);
            groups[k].damping_shortening += base * force_velocity_slope(0.0, m);
            groups[k].damping_parallel += m.damping / mu.l_opt_m * mu.pcsa_m2 * r * r;
        }
        let [flexor, extensor] = groups;
        let parallel = flexor.damping_parallel + extensor.damping_parallel;
        SmallSignal {
            theta,
            flexor_activation: a_f,
            extensor_activation: a_e,
            moment: here[0].0 + here[0].1 + here[1].0 + here[1].1,
            flexor,
            extensor,
            stiffness: flexor.stiffness_active
                + flexor.stiffness_passive
                + extensor.stiffness_active
                + extensor.stiffness_passive,
            damping_flexing: flexor.damping_shortening + extensor.damping_stretched + parallel,
            damping_extending: flexor.damping_stretched + extensor.damping_shortening + parallel,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::data::{ElbowAxis, Landmarks, PathPoint};

    /// The bundled arm with a planar, hand-checkable geometry: elbow at the origin,
    /// axis +z, humerus along +y above the elbow; at θ the forearm points along
    /// (sin θ, −cos θ, 0) (θ = 0: straight down, in line with the humerus).
    fn planar(theta0: f64, a: f64, b: f64) -> ArmModel {
        let mut d = ArmModel::bundled().expect("bundled arm").data;
        d.reference_flexion_deg = theta0.to_degrees();
        d.elbow_axis = ElbowAxis {
            point_m: [0.0; 3],
            direction: [0.0, 0.0, 2.0],
        };
        let forearm = |len: f64| [len * theta0.sin(), -len * theta0.cos(), 0.0];
        d.landmarks = Landmarks {
            shoulder_centre_m: [0.0, 0.3, 0.0],
            wrist_centre_m: forearm(0.25),
        };
        let p = |body, position_m| PathPoint {
            label: String::new(),
            bone: String::new(),
            body,
            position_m,
        };
        // One muscle from the humerus axis (a above the elbow) to the forearm axis
        // (b from the elbow).
        let m = &mut d.muscles[0];
        m.origin = p(Body::UpperArm, [0.0, a, 0.0]);
        m.via_points.clear();
        m.insertion = p(Body::LowerArm, forearm(b));
        ArmModel::from_data(d, "planar").expect("valid")
    }

    #[test]
    fn moment_arm_of_a_point_on_the_rotating_forearm_is_analytic() {
        // The origin is a from the elbow on the humerus axis, the insertion b along the
        // forearm axis; the angle between them at the elbow is π − θ, so
        // L² = a² + b² + 2ab·cos θ and r = −dL/dθ = a·b·sin θ / L (positive: it flexes).
        let (a, b) = (0.12, 0.04);
        let arm = planar(88f64.to_radians(), a, b);
        for deg in [5.0, 30.0, 60.0, 88.0, 100.0, 130.0, 150.0] {
            let t = f64::to_radians(deg);
            let l = (a * a + b * b + 2.0 * a * b * t.cos()).sqrt();
            assert!(
                (arm.muscle_length(0, t) - l).abs() < 1e-12,
                "length at {deg}°"
            );
            let r = a * b * t.sin() / l;
            assert!(
                (arm.moment_arm(0, t) - r).abs() < 1e-8,
                "r at {deg}°: {} vs {r}",
                arm.moment_arm(0, t)
            );
        }
    }

    #[test]
    fn rotation_angle_is_the_spec_flexion_angle() {
        // In the planar arm θ is known by construction: the wrist at θ must be at
        // 0.25·(sin θ, −cos θ, 0), and the measured angle must equal θ.
        let arm = planar(88f64.to_radians(), 0.1, 0.03);
        for deg in [0.0, 10.0, 45.0, 88.0, 120.0, 140.0] {
            let t = f64::to_radians(deg);
            let w = arm.lower_arm_point(
                &Vector3::new(
                    0.25 * 88f64.to_radians().sin(),
                    -0.25 * 88f64.to_radians().cos(),
                    0.0,
                ),
                t,
            );
            assert!(
                (w - Vector3::new(0.25 * t.sin(), -0.25 * t.cos(), 0.0)).norm() < 1e-12,
                "wrist at {deg}°"
            );
            assert!((arm.measured_flexion(t) - t).abs() < 1e-12);
        }
        // θ = 0 is full extension: forearm in line with the humerus, pointing away.
        let w = arm.lower_arm_point(&v3(arm.data.landmarks.wrist_centre_m), 0.0);
        assert!((w.normalize() - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn bundled_arm_theta_is_consistent_and_flexion_lifts_the_hand() {
        let arm = ArmModel::bundled().unwrap();
        for deg in [0.0, 25.0, 88.0, 130.0] {
            let t = f64::to_radians(deg);
            assert!(
                (arm.measured_flexion(t) - t).abs() < 1e-9,
                "θ measured at {deg}°"
            );
        }
        // Upper arm hangs ~30° forward: flexing beyond 88° raises the wrist (z up).
        let w0 = v3(arm.data.landmarks.wrist_centre_m);
        assert!(arm.lower_arm_point(&w0, 1.8).z > w0.z);
        // Unprojected angle between the two axes differs from θ only by the carrying
        // angle's small contribution near 90°.
        let l = &arm.data.landmarks;
        let h = arm.axis_point - v3(l.shoulder_centre_m);
        let f = w0 - arm.axis_point;
        let raw = (h.dot(&f) / (h.norm() * f.norm())).acos().to_degrees();
        assert!((raw - 88.0).abs() < 2.0, "unprojected angle {raw}°");
    }

    #[test]
    fn lower_arm_moves_rigidly_and_upper_arm_stays() {
        let arm = ArmModel::bundled().unwrap();
        let t0 = arm.theta0();
        for (i, m) in arm.muscles().iter().enumerate() {
            let at0 = arm.path_points(i, t0);
            for deg in [25.0, 60.0, 130.0] {
                let at = arm.path_points(i, f64::to_radians(deg));
                let bodies: Vec<Body> = m.points().map(|p| p.body).collect();
                for j in 0..at.len() {
                    // distance to the axis point is kept by a rotation about the axis
                    let (c, _) = arm.axis();
                    assert!(((at[j] - c).norm() - (at0[j] - c).norm()).abs() < 1e-12);
                    if bodies[j] == Body::UpperArm {
                        assert_eq!(at[j], at0[j]);
                    }
                    for k in 0..at.len() {
                        if bodies[j] == bodies[k] {
                            let d = (at[j] - at[k]).norm() - (at0[j] - at0[k]).norm();
                            assert!(d.abs() < 1e-12, "{}: points {j}, {k} at {deg}°", m.name);
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn moment_arm_signs_follow_the_groups() {
        let arm = ArmModel::bundled().unwrap();
        for (i, m) in arm.muscles().iter().enumerate() {
            for deg in [50.0, 88.0, 130.0] {
                let r = arm.moment_arm(i, f64::to_radians(deg));
                match m.group {
                    MuscleGroup::Flexor => assert!(r > 0.0, "{} r = {r} at {deg}°", m.name),
                    MuscleGroup::Extensor => assert!(r < 0.0, "{} r = {r} at {deg}°", m.name),
                }
            }
        }
    }

    #[test]
    fn small_signal_damping_matches_the_hand_formula_for_one_muscle() {
        // One flexor at its optimum length: damping when stretched must be
        // a·σ_max·PCSA·r²·(C_mvl − 1)/C_leng / (5·l_opt) (docs/model.md §4 note).
        let (a, b) = (0.12, 0.04);
        let mut arm = planar(88f64.to_radians(), a, b);
        let t = 88f64.to_radians();
        let l = arm.muscle_length(0, t);
        {
            let m = &mut arm.data.muscles[0];
            m.l_opt_m = l;
            m.group = MuscleGroup::Flexor;
        }
        arm.data.muscles.truncate(1);
        let s = arm.small_signal(t, 0.1, 0.05);
        let mat = arm.material(MuscleGroup::Flexor).clone();
        let mu = &arm.data.muscles[0];
        let r = arm.moment_arm(0, t);
        let expected =
            0.1 * mat.sigma_max * mu.pcsa_m2 * r * r * (mat.c_mvl - 1.0) / mat.c_leng / (5.0 * l);
        assert!((s.flexor.damping_stretched - expected).abs() < 1e-9 * expected);
        let expected_conc = expected / ((mat.c_mvl - 1.0) / mat.c_leng) * (1.0 + 1.0 / mat.c_short);
        assert!((s.flexor.damping_shortening - expected_conc).abs() < 1e-9 * expected);
        assert_eq!(s.extensor.damping_stretched, 0.0);
        assert!(
            (s.damping_extending - (expected + s.flexor.damping_parallel)).abs() < 1e-9 * expected
        );
    }
}
