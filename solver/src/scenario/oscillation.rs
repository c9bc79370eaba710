//! A small prescribed elbow oscillation with the muscles off, and the dynamic
//! stiffness it measures: what the lower arm (rigid or deformable) and the passive
//! muscles resist a sinusoidal turn with (docs/deformable-arm.md §11.6, docs/armsim.md).
//!
//! The lower arm is driven about the elbow axis through
//!
//! θ(t) = θ0 + A·w(t)·sin(ωt),
//!
//! with w a quintic smoothstep from 0 to 1 over the first cycle (so the drive starts
//! at rest: θ̇(0) = θ̈(0) = 0) and 1 after. Gravity is off, both muscle groups are at
//! zero activation (their parallel elastic and damping elements still act, and the
//! joint spring of docs/model.md §6), the elbow damper is an option. On the
//! deformable arm only the proximal ulna patch (body [`LOWER_ARM_BODY`]) is driven;
//! the rest of the lower arm follows through the beams, the radio-ulnar joints and
//! the flesh.
//!
//! **Drive moment.** What is fitted is the moment the drive applies to the driven
//! body about the axis, M_d = n·R_p (R_p the constraint's reaction moment about the
//! axis point p; flexion positive): the moment it takes to turn the arm. It is
//! −(M − I·θ̈) in the notation of [`super`], but needs no inertia: on the deformable
//! arm the lower arm does not turn rigidly with the driven body, so no I·θ̈ can be
//! added. For a lower arm that turns rigidly, resisted by a linear spring k and
//! damper c, M_d = M0 + k·(θ − θ0) + c·θ̇ + I·θ̈.
//!
//! **Fit.** Over the `cycles` full cycles after the ramp cycle, least squares of
//! M_d(t) = M0 + k_dyn·(θ − θ0) + c·θ̇. Since θ̈ = −ω²(θ − θ0) there, k and I cannot
//! be told apart at one frequency: the fit gives the in-phase dynamic stiffness
//! k_dyn = k − I·ω² (the real part of K*(ω) = k − Iω² + iωc) and the damping c (its
//! quadrature part over ω). Reported with it: k with I held at the rigid lower arm's
//! inertia about the axis (`ArmModel::lower_arm_inertia`), k_I = k_dyn + I_rigid·ω²,
//! and, given two or more frequencies, k and an apparent inertia from the line
//! k_dyn = k − I·ω² through all of them ([`stiffness_and_inertia`]).
//!
//! Each sample is the mean over the engine's steps in one sampling interval of the
//! drive's reaction and of the time it belongs to (`Body::reaction_time`); θ, θ̇, θ̈
//! are the prescribed motion's closed form at that time. The mean filters the
//! step-to-step jitter of the reaction (the deformable arm's step does not divide the
//! sampling interval, and its flesh rings); over 1 ms it attenuates a 5 Hz sinusoid
//! by 4·10⁻⁵.

use std::time::Instant;

use nalgebra::{Matrix3, Vector3};
use serde_json::{json, Map, Value};

use super::{round, LowerArm, ScenarioError, NO_ACTIVATION};
use crate::arm::fe_model::{self, ElbowDrive, FeArmOptions, ELBOW_JOINT, LOWER_ARM_BODY};
use crate::arm::ArmModel;
use crate::fe::curve::Curve;
use crate::fe::{SimError, Simulation};

use super::prescribed::drive_table;
use super::profile::{smoothstep, smoothstep_d1, smoothstep_d2};

/// The prescribed motion θ0 + A·w(t)·sin(ωt), w ramping 0 → 1 over the first cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Oscillation {
    /// θ0 [rad].
    pub center: f64,
    /// A [rad].
    pub amplitude: f64,
    /// f [Hz].
    pub frequency: f64,
}

impl Oscillation {
    /// ω [rad/s].
    pub fn omega(&self) -> f64 {
        2.0 * std::f64::consts::PI * self.frequency
    }

    /// The ramp's duration: one cycle [s].
    pub fn ramp(&self) -> f64 {
        1.0 / self.frequency
    }

    /// (w, w', w'') at t.
    fn window(&self, t: f64) -> (f64, f64, f64) {
        let tr = self.ramp();
        let u = t / tr;
        (
            smoothstep(u),
            smoothstep_d1(u) / tr,
            smoothstep_d2(u) / (tr * tr),
        )
    }

    /// θ(t) [rad].
    pub fn angle(&self, t: f64) -> f64 {
        let (w, _, _) = self.window(t);
        self.center + self.amplitude * w * (self.omega() * t).sin()
    }

    /// θ̇(t) [rad/s].
    pub fn velocity(&self, t: f64) -> f64 {
        let (w, w1, _) = self.window(t);
        let om = self.omega();
        let (s, c) = (om * t).sin_cos();
        self.amplitude * (w1 * s + w * om * c)
    }

    /// θ̈(t) [rad/s²].
    pub fn acceleration(&self, t: f64) -> f64 {
        let (w, w1, w2) = self.window(t);
        let om = self.omega();
        let (s, c) = (om * t).sin_cos();
        self.amplitude * (w2 * s + 2.0 * w1 * om * c - w * om * om * s)
    }
}

/// How to run one oscillation.
#[derive(Clone, Debug, PartialEq)]
pub struct OscillationOptions {
    pub lower_arm: LowerArm,
    /// f [Hz].
    pub frequency_hz: f64,
    /// A [rad].
    pub amplitude: f64,
    /// θ0 [rad] (None: the arm's reference posture, 88°).
    pub center: Option<f64>,
    /// Full cycles analysed after the ramp cycle.
    pub cycles: usize,
    /// The elbow damper [N m s/rad] (0 = none, docs/model.md §6's joint).
    pub elbow_damping: f64,
    /// Upper bound of the explicit step [s] (the step of the rigid arm; the
    /// deformable arm's is set by its flesh and beams).
    pub dt: f64,
    /// Sampling interval [s].
    pub sample_interval: f64,
}

impl Default for OscillationOptions {
    fn default() -> Self {
        OscillationOptions {
            lower_arm: LowerArm::Rigid,
            frequency_hz: 1.0,
            amplitude: 2f64.to_radians(),
            center: None,
            cycles: 1,
            elbow_damping: 0.0,
            dt: 1e-4,
            sample_interval: 1e-3,
        }
    }
}

impl OscillationOptions {
    /// Simulated time [s]: the ramp cycle and the analysed ones.
    pub fn duration(&self) -> f64 {
        (1 + self.cycles) as f64 / self.frequency_hz
    }

    fn check(&self) -> Result<(), ScenarioError> {
        let bad = |m: String| Err(ScenarioError::Options(format!("oscillation: {m}")));
        if !(self.frequency_hz.is_finite() && self.frequency_hz > 0.0) {
            return bad(format!("frequency {} Hz must be > 0", self.frequency_hz));
        }
        if !(self.amplitude.is_finite() && self.amplitude > 0.0 && self.amplitude <= 0.35) {
            return bad(format!(
                "amplitude {}° must be in (0, 20]°",
                self.amplitude.to_degrees()
            ));
        }
        if self.cycles == 0 {
            return bad("at least one cycle must be analysed".into());
        }
        if !(self.elbow_damping.is_finite() && self.elbow_damping >= 0.0) {
            return bad(format!("elbow damping {} must be >= 0", self.elbow_damping));
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return bad(format!("dt {} must be > 0", self.dt));
        }
        if !(self.sample_interval.is_finite() && self.sample_interval >= self.dt) {
            return bad(format!(
                "sample interval {} must be >= the step {}",
                self.sample_interval, self.dt
            ));
        }
        let per_cycle = 1.0 / (self.frequency_hz * self.sample_interval);
        if per_cycle < 20.0 {
            return bad(format!(
                "{} Hz gives only {per_cycle:.1} samples per cycle at {} s (at least 20)",
                self.frequency_hz, self.sample_interval
            ));
        }
        Ok(())
    }
}

/// The sampled oscillation (one value per sampling interval).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OscillationTrace {
    /// End of the sampling interval [s].
    pub time: Vec<f64>,
    /// Mean reaction time of the interval's steps [s]: the drive moment belongs to it.
    pub reaction_time: Vec<f64>,
    /// θ, θ̇, θ̈ of the prescribed motion at `reaction_time`.
    pub angle: Vec<f64>,
    pub velocity: Vec<f64>,
    pub acceleration: Vec<f64>,
    /// M_d = n·R_p, mean over the interval [N m].
    pub drive_moment: Vec<f64>,
    /// The FE joint's angle at `time` [rad].
    pub joint_angle: Vec<f64>,
    /// Work done on the model by the drive (and any load) so far, the engine's
    /// energy account (`Energies::external`) [J].
    pub external_work: Vec<f64>,
    /// What the engine books as damping so far (`Energies::damping`) [J]: the
    /// muscles' parallel damping, the elbow damper if any and, on the deformable
    /// arm, the flesh's Prony viscosity.
    pub engine_damping_energy: Vec<f64>,
    /// Time the energy values belong to (`Energies::time`) [s].
    pub energy_time: Vec<f64>,
    pub steps: u64,
    pub wall_time_s: f64,
    pub max_energy_drift: f64,
}

/// The least-squares fit of one oscillation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OscillationFit {
    /// M0 [N m].
    pub offset: f64,
    /// k_dyn = k − I·ω² [N m/rad].
    pub dynamic_stiffness: f64,
    /// c [N m s/rad].
    pub damping: f64,
    /// Coefficient of determination of the fit.
    pub r_squared: f64,
    /// RMS of the residual [N m].
    pub rms_residual: f64,
    pub samples: usize,
}

/// One finished oscillation.
#[derive(Clone, Debug)]
pub struct OscillationRun {
    pub options: OscillationOptions,
    pub motion: Oscillation,
    pub trace: OscillationTrace,
    pub fit: OscillationFit,
    /// The rigid lower arm's inertia about the elbow axis [kg m²]
    /// (`ArmModel::lower_arm_inertia`), with which k_I is reported.
    pub rigid_inertia: f64,
    /// The built lower arm's inertia about the axis [kg m²] (as the engine assembles
    /// the deformable one; the rigid one's otherwise).
    pub model_inertia: f64,
    /// [t0, t1]: the analysed window [s].
    pub window: [f64; 2],
    /// Work of the drive over the analysed cycles, per cycle, from the engine's
    /// energy account [J].
    pub external_work_per_cycle: f64,
    /// What the engine booked as damping per analysed cycle [J] (see
    /// [`OscillationTrace::engine_damping_energy`]).
    pub engine_damping_per_cycle: f64,
    /// The engine's mean step [s].
    pub mean_dt: f64,
}

impl OscillationRun {
    /// k with I held at the rigid arm's inertia: k_dyn + I_rigid·ω² [N m/rad].
    pub fn stiffness_with_rigid_inertia(&self) -> f64 {
        self.fit.dynamic_stiffness + self.rigid_inertia * self.motion.omega().powi(2)
    }

    /// π·c·ω·A²: the energy a damper c dissipates per cycle of this motion [J].
    pub fn fitted_dissipation_per_cycle(&self) -> f64 {
        std::f64::consts::PI
            * self.fit.damping
            * self.motion.omega()
            * self.motion.amplitude.powi(2)
    }

    /// The run's figures as JSON (SI units).
    pub fn summary(&self) -> Map<String, Value> {
        let o = &self.options;
        let mut m = Map::new();
        m.insert("lower_arm".into(), json!(o.lower_arm));
        m.insert("frequency_hz".into(), json!(o.frequency_hz));
        m.insert("omega_rad_per_s".into(), round(self.motion.omega(), 6));
        m.insert(
            "dynamic_stiffness_nm_per_rad".into(),
            round(self.fit.dynamic_stiffness, 5),
        );
        m.insert("damping_nms_per_rad".into(), round(self.fit.damping, 6));
        m.insert(
            "stiffness_with_rigid_inertia_nm_per_rad".into(),
            round(self.stiffness_with_rigid_inertia(), 5),
        );
        m.insert("rigid_inertia_kgm2".into(), round(self.rigid_inertia, 7));
        m.insert("model_inertia_kgm2".into(), round(self.model_inertia, 7));
        m.insert("offset_nm".into(), round(self.fit.offset, 6));
        m.insert("r_squared".into(), round(self.fit.r_squared, 7));
        m.insert("rms_residual_nm".into(), round(self.fit.rms_residual, 7));
        m.insert("samples".into(), json!(self.fit.samples));
        m.insert(
            "window_s".into(),
            json!([round(self.window[0], 6), round(self.window[1], 6)]),
        );
        m.insert(
            "dissipation_per_cycle_fit_j".into(),
            round(self.fitted_dissipation_per_cycle(), 9),
        );
        m.insert(
            "dissipation_per_cycle_engine_j".into(),
            round(self.external_work_per_cycle, 9),
        );
        m.insert(
            "engine_damping_per_cycle_j".into(),
            round(self.engine_damping_per_cycle, 9),
        );
        m.insert("elbow_damping_nms_per_rad".into(), json!(o.elbow_damping));
        m.insert("steps".into(), json!(self.trace.steps));
        m.insert("mean_dt_s".into(), json!(self.mean_dt));
        m.insert("wall_time_s".into(), round(self.trace.wall_time_s, 3));
        m.insert(
            "max_energy_drift".into(),
            json!(self.trace.max_energy_drift),
        );
        m
    }
}

/// Least squares of `moment` = M0 + k_dyn·(θ − center) + c·θ̇ over the samples whose
/// reaction time lies in `window`. None if there are fewer than 4 or the normal
/// equations are singular.
pub fn fit_oscillation(
    tr: &OscillationTrace,
    center: f64,
    window: [f64; 2],
) -> Option<OscillationFit> {
    let idx: Vec<usize> = (0..tr.reaction_time.len())
        .filter(|&i| (window[0]..=window[1]).contains(&tr.reaction_time[i]))
        .collect();
    if idx.len() < 4 {
        return None;
    }
    let row = |i: usize| Vector3::new(1.0, tr.angle[i] - center, tr.velocity[i]);
    let mut ata = Matrix3::zeros();
    let mut atb = Vector3::zeros();
    for &i in &idx {
        let r = row(i);
        ata += r * r.transpose();
        atb += r * tr.drive_moment[i];
    }
    let x = ata.lu().solve(&atb)?;
    let n = idx.len() as f64;
    let mean = idx.iter().map(|&i| tr.drive_moment[i]).sum::<f64>() / n;
    let (mut ss_res, mut ss_tot) = (0.0, 0.0);
    for &i in &idx {
        let e = tr.drive_moment[i] - row(i).dot(&x);
        ss_res += e * e;
        ss_tot += (tr.drive_moment[i] - mean).powi(2);
    }
    Some(OscillationFit {
        offset: x[0],
        dynamic_stiffness: x[1],
        damping: x[2],
        r_squared: if ss_tot > 0.0 {
            1.0 - ss_res / ss_tot
        } else {
            f64::NAN
        },
        rms_residual: (ss_res / n).sqrt(),
        samples: idx.len(),
    })
}

/// The line k_dyn(ω) = k − I·ω² through (ω [rad/s], k_dyn [N m/rad]) pairs of two or
/// more distinct frequencies: (k [N m/rad], I [kg m²]).
pub fn stiffness_and_inertia(points: &[(f64, f64)]) -> Option<(f64, f64)> {
    let pts: Vec<(f64, f64)> = points.iter().map(|&(w, k)| (w * w, k)).collect();
    let (slope, intercept) = super::analysis::fit_line(&pts)?;
    Some((intercept, -slope))
}

/// Runs one oscillation and fits it.
pub fn run_oscillation(
    arm: &ArmModel,
    opts: &OscillationOptions,
) -> Result<OscillationRun, ScenarioError> {
    opts.check()?;
    let label = format!(
        "oscillation at {} Hz ({} lower arm)",
        opts.frequency_hz,
        match opts.lower_arm {
            LowerArm::Rigid => "rigid",
            LowerArm::Deformable => "deformable",
        }
    );
    let sim_err = |source: SimError| ScenarioError::Run {
        what: label.clone(),
        source,
    };
    let motion = Oscillation {
        center: opts.center.unwrap_or_else(|| arm.theta0()),
        amplitude: opts.amplitude,
        frequency: opts.frequency_hz,
    };
    let duration = opts.duration();
    let fe_opts = |angle: Curve| FeArmOptions {
        drive: ElbowDrive::Prescribed { angle },
        muscle_damping: true,
        flexor_activation: NO_ACTIVATION,
        extensor_activation: NO_ACTIVATION,
        gravity: false,
        dt_max: opts.dt,
        elbow_damping: opts.elbow_damping,
        lower_arm: opts.lower_arm.fe_model(),
        ..FeArmOptions::default()
    };
    // The drive's table needs the FE step (`prescribed::drive_table`): the
    // deformable arm's is its own stable step, found on the model at rest.
    let step = match opts.lower_arm {
        LowerArm::Rigid => opts.dt,
        LowerArm::Deformable => {
            let probe = fe_model::build(
                arm,
                &fe_opts(Curve::Constant {
                    value: motion.center,
                }),
            )?;
            let mut sim = Simulation::new(&probe.model).map_err(sim_err)?;
            let (stable, _) = sim.stable_dt().map_err(sim_err)?;
            stable.min(opts.dt)
        }
    };
    let fe = fe_model::build(
        arm,
        &fe_opts(drive_table(duration, step, |t| motion.angle(t))),
    )?;
    let started = Instant::now();
    let mut sim = Simulation::new(&fe.model).map_err(sim_err)?;
    for name in [fe_model::FLEXOR_MATERIAL, fe_model::EXTENSOR_MATERIAL] {
        sim.set_group_activation(name, NO_ACTIVATION)
            .map_err(sim_err)?;
    }
    let mut tr = OscillationTrace::default();
    let n_samples = (duration / opts.sample_interval).round() as usize;
    let no_body = || {
        sim_err(SimError::NoSuch {
            what: "body",
            index: LOWER_ARM_BODY,
        })
    };
    for k in 1..=n_samples {
        let t = k as f64 * opts.sample_interval;
        let (mut sum_w, mut sum_t, mut sum_m) = (0.0, 0.0, 0.0);
        while sim.time() < t {
            // Single steps while more than two remain, then `advance`, which lands
            // on t without leaving a sliver of a step.
            let h = if sim.last_dt() > 0.0 {
                sim.last_dt()
            } else {
                step
            };
            if sim.time() + 2.5 * h < t {
                sim.step().map_err(sim_err)?;
            } else {
                sim.advance(t).map_err(sim_err)?;
            }
            let body = sim.body(LOWER_ARM_BODY).ok_or_else(no_body)?;
            let w = sim.last_dt();
            sum_w += w;
            sum_t += w * body.reaction_time;
            sum_m += w * fe.axis.dot(&body.reaction_moment_about(&fe.axis_point));
        }
        let t_r = sum_t / sum_w;
        tr.time.push(t);
        tr.reaction_time.push(t_r);
        tr.angle.push(motion.angle(t_r));
        tr.velocity.push(motion.velocity(t_r));
        tr.acceleration.push(motion.acceleration(t_r));
        tr.drive_moment.push(sum_m / sum_w);
        tr.joint_angle
            .push(sim.joint_angle(ELBOW_JOINT).unwrap_or(f64::NAN));
        let e = sim.energies();
        tr.external_work.push(e.external);
        tr.engine_damping_energy.push(e.damping);
        tr.energy_time.push(e.time);
        tr.max_energy_drift = tr.max_energy_drift.max(e.drift);
    }
    tr.steps = sim.steps();
    tr.wall_time_s = started.elapsed().as_secs_f64();
    let window = [motion.ramp(), duration];
    let fit = fit_oscillation(&tr, motion.center, window)
        .ok_or_else(|| ScenarioError::Options(format!("{label}: too few samples to fit")))?;
    // Energy over the analysed cycles, between the samples nearest the window's ends.
    let at = |times: &[f64], values: &[f64], t0: f64| {
        let i = times
            .iter()
            .enumerate()
            .min_by(|a, b| (a.1 - t0).abs().total_cmp(&(b.1 - t0).abs()))
            .map_or(0, |(i, _)| i);
        (times[i], values[i])
    };
    let per_cycle = |values: &[f64]| {
        let (ta, a) = at(&tr.energy_time, values, window[0]);
        let (tb, b) = at(&tr.energy_time, values, window[1]);
        (b - a) / ((tb - ta) * opts.frequency_hz)
    };
    Ok(OscillationRun {
        options: opts.clone(),
        motion,
        external_work_per_cycle: per_cycle(&tr.external_work),
        engine_damping_per_cycle: per_cycle(&tr.engine_damping_energy),
        mean_dt: tr.time.last().copied().unwrap_or(0.0) / tr.steps.max(1) as f64,
        trace: tr,
        fit,
        rigid_inertia: arm.lower_arm_inertia(false),
        model_inertia: fe.inertia_about_axis,
        window,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn motion() -> Oscillation {
        Oscillation {
            center: 88f64.to_radians(),
            amplitude: 2f64.to_radians(),
            frequency: 2.0,
        }
    }

    #[test]
    fn the_motion_starts_at_rest_and_its_closed_forms_are_one_function() {
        let m = motion();
        assert_eq!(m.angle(0.0), m.center);
        assert_eq!(m.velocity(0.0), 0.0);
        assert_eq!(m.acceleration(0.0), 0.0);
        let h = 1e-6;
        let mut t = 0.0013;
        while t < 1.5 {
            let v = (m.angle(t + h) - m.angle(t - h)) / (2.0 * h);
            let a = (m.velocity(t + h) - m.velocity(t - h)) / (2.0 * h);
            assert!((v - m.velocity(t)).abs() < 1e-7, "v at {t}");
            assert!((a - m.acceleration(t)).abs() < 1e-5, "a at {t}");
            t += 0.0171;
        }
        // After the ramp cycle: the pure sinusoid.
        let t = 0.8;
        let w = m.omega();
        assert!((m.angle(t) - m.center - m.amplitude * (w * t).sin()).abs() < 1e-15);
        assert!((m.acceleration(t) + w * w * (m.angle(t) - m.center)).abs() < 1e-12);
    }

    #[test]
    fn the_fit_recovers_a_spring_damper_and_mass_from_a_closed_form_trace() {
        // M_d = M0 + k·Δθ + c·θ̇ + I·θ̈ sampled after the ramp: k_dyn = k − Iω², c.
        let m = motion();
        let (m0, k, c, i) = (0.3, 4.0, 0.05, 0.0324);
        let mut tr = OscillationTrace::default();
        for n in 0..1500 {
            let t = n as f64 * 1e-3 + 0.0004;
            tr.reaction_time.push(t);
            tr.angle.push(m.angle(t));
            tr.velocity.push(m.velocity(t));
            tr.acceleration.push(m.acceleration(t));
            tr.drive_moment
                .push(m0 + k * (m.angle(t) - m.center) + c * m.velocity(t) + i * m.acceleration(t));
        }
        let fit = fit_oscillation(&tr, m.center, [0.5, 1.5]).unwrap();
        let w2 = m.omega().powi(2);
        assert!((fit.dynamic_stiffness - (k - i * w2)).abs() < 1e-9);
        assert!((fit.damping - c).abs() < 1e-11);
        assert!((fit.offset - m0).abs() < 1e-11);
        assert!((fit.r_squared - 1.0).abs() < 1e-12);
        // Across frequencies the line k_dyn(ω) gives k and I back.
        let pts: Vec<(f64, f64)> = [1.0, 2.0, 5.0]
            .iter()
            .map(|f: &f64| {
                let w = 2.0 * std::f64::consts::PI * f;
                (w, k - i * w * w)
            })
            .collect();
        let (k_fit, i_fit) = stiffness_and_inertia(&pts).unwrap();
        assert!((k_fit - k).abs() < 1e-10 && (i_fit - i).abs() < 1e-13);
    }

    #[test]
    fn bad_options_are_named() {
        let arm = ArmModel::bundled().unwrap();
        for (opts, what) in [
            (
                OscillationOptions {
                    frequency_hz: 0.0,
                    ..OscillationOptions::default()
                },
                "frequency",
            ),
            (
                OscillationOptions {
                    cycles: 0,
                    ..OscillationOptions::default()
                },
                "cycle",
            ),
            (
                OscillationOptions {
                    elbow_damping: -1.0,
                    ..OscillationOptions::default()
                },
                "elbow damping",
            ),
            (
                OscillationOptions {
                    frequency_hz: 100.0,
                    ..OscillationOptions::default()
                },
                "samples per cycle",
            ),
        ] {
            let e = run_oscillation(&arm, &opts).unwrap_err().to_string();
            assert!(e.contains(what), "{e}");
        }
    }
}
