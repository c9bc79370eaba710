//! Table 3's closed-loop simulations (docs/model.md §7): 26–27 (gravity) and 29–32 (the
//! volunteer rig's pulse) on the rigid lower arm with the revolute elbow, the FE arm
//! as co-simulation master of the controller ([`crate::cosim::master`]).
//!
//! A [`ClosedLoopScenario`] is plain data: it comes from Table 3
//! ([`ClosedLoopScenario::table3`]) or from a JSON file
//! ([`ClosedLoopScenario::from_json_file`]) with the same fields. The controller's
//! parameters are set before initialization: the scenario's gains and extensor
//! co-contraction, and M_f, M_e and the balanced flexor share c_f from the arm model
//! ([`ArmModel::capacities`]), the rest at the paper's values (Table 2).
//!
//! Definitions of the summary keys are in `docs/closed-loop.md`.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::{json, Map, Value};

use super::analysis::muscle_moment;
use super::table3::{ClosedLoopLoad, ElbowJoint, Gains, Kind, LowerArm};
use super::{lookup, round, run_output, RunResult, ScenarioError, Trace};
use crate::arm::contact_elbow::ContactElbowParams;
use crate::arm::deformable::DeformableArmParams;
use crate::arm::fe_model::{self, ElbowDrive, FeArmOptions, LowerArmModel, VolunteerRig};
use crate::arm::ArmModel;
use crate::cosim::master::{
    self, ClosedLoopTrace, ControllerLink, InProcessController, Integrator, LinkInputs,
    MasterOptions,
};

/// docs/model.md §4.3 / paper text: 5 % extensor co-contraction in 26–34.
pub const EXTENSOR_COCONTRACTION: f64 = 0.05;

/// The elbow damper of the closed-loop runs [N m s/rad]: a linear rotational damper
/// in the revolute elbow that **the paper's model does not have**. It stands in for
/// a damping source the rigid lower arm lacks (where that damping lives — the soft
/// tissue across the elbow, a deformable forearm — is an open question), and its
/// value is chosen for stability, not measured: simulation 27 (gains 34/97/1.5)
/// oscillates with growing amplitude at 1.2 N m s/rad and settles at 1.3, so 2.6 is
/// twice that edge. `tests/closed_loop.rs` ties the value to the edge: the loop must
/// swing up at 0.4× and settle at 0.55× this constant. Runs without feedback
/// (simulation 26) have nothing to stabilise and run without it. `docs/closed-loop.md`
/// §3 has the measurements, and the amplitude dependence of the need.
pub const ELBOW_DAMPER_NMS_PER_RAD: f64 = 2.6;

/// How a run shows its elbow damper beside every result (CLI line, plot, report):
/// `None` when it has none.
pub fn elbow_damper_label(damping_nms_per_rad: f64, off_at_s: Option<f64>) -> Option<String> {
    let until = off_at_s.map_or(String::new(), |t| format!(" until {t} s"));
    (damping_nms_per_rad > 0.0)
        .then(|| format!("elbow damper {damping_nms_per_rad} N m s/rad{until} (not in the paper)"))
}

/// The pulse starts at this time [s] (the posture is recorded before it).
pub const PULSE_START_S: f64 = 0.1;

/// A closed-loop simulation, as data (`armsim run FILE.json` reads this).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClosedLoopScenario {
    /// Table 3 id, if it is one of its rows.
    #[serde(default)]
    pub id: Option<u32>,
    /// Free text shown in reports.
    pub load_case: String,
    /// Simulated time [s].
    pub duration_s: f64,
    /// Gravity on at t = 0 or the rig's pulse.
    pub load: ClosedLoopLoad,
    pub gains: Gains,
    /// c_e; c_f is computed from the arm so that the co-contraction moment is zero
    /// at 88°.
    #[serde(default = "default_cocontraction")]
    pub extensor_cocontraction: f64,
    /// `rigid` (one body) or `deformable` (the generated FE forearm; docs/deformable-arm.md).
    #[serde(default = "default_lower_arm")]
    pub lower_arm: LowerArm,
    /// `revolute` (a hinge) or `contact` (bones in contact held by ligaments;
    /// docs/contact-elbow.md).
    #[serde(default = "default_elbow")]
    pub elbow_joint: ElbowJoint,
    /// The contact elbow's parameters (`ContactElbowParams`, docs/contact-elbow.md
    /// §5; fields left out keep their defaults). Only with the contact elbow.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact_elbow: Option<ContactElbowParams>,
    /// Add the 0.4 kg hand mass (29–34).
    #[serde(default)]
    pub hand_mass: bool,
    /// Linear elbow damping [N m s/rad] (see [`ELBOW_DAMPER_NMS_PER_RAD`]).
    #[serde(default = "default_elbow_damping")]
    pub elbow_damping_nms_per_rad: f64,
    /// Switch the elbow damper off at this time [s] (at the first macro step that
    /// ends there or later): a settling phase with the damper, then the loop on its
    /// own, e.g. to start a pulse test from a settled deformable arm. None: it stays.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elbow_damper_off_at_s: Option<f64>,
    /// The posture to hold [deg] (default θ0 = 88°).
    #[serde(default)]
    pub reference_deg: Option<f64>,
    /// Pulse: peak [N], duration [s], start [s] (docs/model.md §6 values by default).
    #[serde(default = "default_pulse_peak")]
    pub pulse_peak_n: f64,
    #[serde(default = "default_pulse_duration")]
    pub pulse_duration_s: f64,
    #[serde(default = "default_pulse_start")]
    pub pulse_start_s: f64,
    /// The deformable lower arm's generator parameters (`DeformableArmParams`,
    /// docs/deformable-arm.md §8; fields left out keep their defaults), e.g. a finer
    /// mesh: `{"cross_section_divisions": 16, "layer_spacing": 0.005}`. Only with
    /// the deformable lower arm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deformable_arm: Option<DeformableArmParams>,
}

/// The longest scenario [s]: 1000 s is a million macro steps at the default 1 ms,
/// whose trace (about 20 columns of f64 per sample, more with the contact elbow)
/// takes some 200 MB in memory before it is written, and hours of computing on the
/// rigid arm; Table 3's runs last 0.4–3 s. A longer `duration_s` is a typo (ms
/// for s) more often than a plan.
pub const MAX_DURATION_S: f64 = 1000.0;

/// A generator parameter's error as `prefix.parameter: message`.
fn deformable_field_error(e: &crate::arm::deformable::DeformableArmError, prefix: &str) -> String {
    use crate::arm::deformable::DeformableArmError;
    match e {
        DeformableArmError::Parameter { parameter, message } => {
            format!("{prefix}.{parameter}: {message}")
        }
        other => format!("{prefix}: {other}"),
    }
}

fn default_cocontraction() -> f64 {
    EXTENSOR_COCONTRACTION
}
fn default_lower_arm() -> LowerArm {
    LowerArm::Rigid
}
fn default_elbow() -> ElbowJoint {
    ElbowJoint::Revolute
}
fn default_elbow_damping() -> f64 {
    ELBOW_DAMPER_NMS_PER_RAD
}
fn default_pulse_peak() -> f64 {
    VolunteerRig::default().pulse_peak
}
fn default_pulse_duration() -> f64 {
    VolunteerRig::default().pulse_duration
}
fn default_pulse_start() -> f64 {
    PULSE_START_S
}

impl ClosedLoopScenario {
    /// Table 3 row `id` (26–34).
    pub fn table3(id: u32) -> Result<ClosedLoopScenario, ScenarioError> {
        let sim = lookup(id).ok_or(ScenarioError::NoSuchSimulation { id })?;
        let Kind::ClosedLoop {
            load,
            gains,
            paper_lower_arm,
            paper_elbow,
            added_mass_kg,
        } = sim.kind
        else {
            return Err(ScenarioError::Options(format!(
                "simulation {id} ({}) is open loop",
                sim.load_case
            )));
        };
        Ok(ClosedLoopScenario {
            id: Some(id),
            load_case: sim.load_case.to_string(),
            duration_s: sim.duration_s,
            load,
            gains,
            extensor_cocontraction: EXTENSOR_COCONTRACTION,
            // Table 3's lower arm: deformable for 26, 27 and 33, rigid for the rest
            // (`--lower-arm` overrides it).
            lower_arm: paper_lower_arm,
            // Table 3's elbow: the contact elbow for 28 and 34 (`--elbow` overrides it).
            elbow_joint: paper_elbow,
            contact_elbow: None,
            hand_mass: added_mass_kg > 0.0,
            // The damper stabilises the feedback loop; without feedback (26: all
            // gains 0) it would only change what the fall shows.
            elbow_damping_nms_per_rad: if gains
                == (Gains {
                    kp: 0.0,
                    ki: 0.0,
                    kd: 0.0,
                }) {
                0.0
            } else {
                ELBOW_DAMPER_NMS_PER_RAD
            },
            reference_deg: None,
            deformable_arm: None,
            elbow_damper_off_at_s: None,
            pulse_peak_n: default_pulse_peak(),
            pulse_duration_s: default_pulse_duration(),
            pulse_start_s: PULSE_START_S,
        })
    }

    /// Reads a scenario from a JSON file; errors name the file and the field.
    pub fn from_json_file(path: &Path) -> Result<ClosedLoopScenario, ScenarioError> {
        let bytes = crate::io::json::read_bytes(path).map_err(|message| ScenarioError::File {
            path: path.to_path_buf(),
            message,
        })?;
        ClosedLoopScenario::from_json_bytes(path, &bytes)
    }

    /// [`ClosedLoopScenario::from_json_file`] on the file's bytes (`path` names it
    /// in errors): parsed with the failing field's path in the message, then
    /// [`ClosedLoopScenario::validate`]d.
    pub fn from_json_bytes(path: &Path, bytes: &[u8]) -> Result<ClosedLoopScenario, ScenarioError> {
        let file_error = |message: String| ScenarioError::File {
            path: path.to_path_buf(),
            message,
        };
        let s: ClosedLoopScenario =
            crate::io::json::from_slice(bytes).map_err(|e| file_error(e.to_string()))?;
        s.validate().map_err(file_error)?;
        Ok(s)
    }

    /// The checks that need the arm, after [`ClosedLoopScenario::validate`]: the
    /// deformable lower arm's parameters against the arm's bones (a cortex thicker
    /// than a bone, a layer spacing that leaves a slice without a layer), without
    /// generating the mesh. The message names the field (`deformable_arm.…`).
    pub fn validate_on(&self, arm: &ArmModel) -> Result<(), String> {
        self.validate()?;
        if self.lower_arm == LowerArm::Deformable {
            let p = self.deformable_arm.clone().unwrap_or_default();
            p.validate(arm)
                .map_err(|e| deformable_field_error(&e, "deformable_arm"))?;
        }
        Ok(())
    }

    /// Checks the values a user can get wrong; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        if let Some(t) = self.elbow_damper_off_at_s {
            if !(t.is_finite() && t >= 0.0) {
                return Err(format!("elbow_damper_off_at_s: {t} must be >= 0"));
            }
            if self.elbow_damping_nms_per_rad == 0.0 {
                return Err("elbow_damper_off_at_s: there is no damper to switch off \
                     (elbow_damping_nms_per_rad is 0)"
                    .into());
            }
        }
        if let Some(p) = &self.contact_elbow {
            if self.elbow_joint != ElbowJoint::Contact {
                return Err(
                    "contact_elbow: the parameters are for the contact elbow, but \
                     elbow_joint is revolute"
                        .into(),
                );
            }
            p.validate()
                .map_err(|e| format!("contact_elbow.{}: {}", e.parameter, e.message))?;
        }
        if let Some(p) = &self.deformable_arm {
            if self.lower_arm != LowerArm::Deformable {
                return Err(format!(
                    "deformable_arm: the generator's parameters are for the deformable lower \
                     arm, but lower_arm is {}",
                    self.lower_arm.name()
                ));
            }
            // Sizes and counts before anything is allocated (the mesh's size limits).
            p.validate_values()
                .map_err(|e| deformable_field_error(&e, "deformable_arm"))?;
        }
        if self.duration_s > MAX_DURATION_S {
            return Err(format!(
                "duration_s: {} s is longer than the {MAX_DURATION_S} s a run may last",
                self.duration_s
            ));
        }
        let positive = [
            ("duration_s", self.duration_s),
            ("pulse_duration_s", self.pulse_duration_s),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name}: {v} must be > 0"));
            }
        }
        for (name, v) in [
            ("gains.kp", self.gains.kp),
            ("gains.ki", self.gains.ki),
            ("gains.kd", self.gains.kd),
            ("pulse_peak_n", self.pulse_peak_n),
            ("pulse_start_s", self.pulse_start_s),
        ] {
            if !v.is_finite() {
                return Err(format!("{name}: {v} must be finite"));
            }
        }
        if !(0.0..=1.0).contains(&self.extensor_cocontraction) {
            return Err(format!(
                "extensor_cocontraction: {} must be in [0, 1]",
                self.extensor_cocontraction
            ));
        }
        if !(self.elbow_damping_nms_per_rad.is_finite() && self.elbow_damping_nms_per_rad >= 0.0) {
            return Err(format!(
                "elbow_damping_nms_per_rad: {} must be >= 0",
                self.elbow_damping_nms_per_rad
            ));
        }
        if let Some(r) = self.reference_deg {
            if !(r.is_finite() && r > 0.0 && r < 180.0) {
                return Err(format!("reference_deg: {r} must be in (0, 180)"));
            }
        }
        Ok(())
    }
}

/// How far the elbow angle may stray from the reference before `armsim run` calls
/// the loop diverged [deg]: 20°. Table 3's closed-loop runs on the rigid arm stay
/// within 3.3° of it (29–32 measured with the default gains), and unstable gains
/// (kp 100 to 1e6 on 32) swing the arm 20–43° away within a second.
pub const DIVERGENCE_DEG: f64 = 20.0;

/// Which controller closes the loop.
#[derive(Clone, Debug, PartialEq)]
pub enum ControllerChoice {
    /// The `controller` crate linked in.
    InProcess,
    /// An FMI 2.0 co-simulation FMU with the variables of `modelDescription/`.
    Fmu(PathBuf),
}

/// How to run a closed-loop simulation.
#[derive(Clone, Debug, PartialEq)]
pub struct ClosedLoopOptions {
    pub controller: ControllerChoice,
    /// Macro step H [s] (default 1 ms).
    pub macro_step: f64,
    /// Upper bound of the FE step [s].
    pub fe_dt: f64,
    /// Force every FE step to this length [s], stable or not (`armsim run
    /// --force-dt`): a step above the stable one makes the run fail, and the error
    /// names the step as the cause. None: the stable step, bounded by `fe_dt`.
    pub fe_dt_force: Option<f64>,
    /// Stop a run with feedback (a gain not 0) when the elbow angle is further
    /// than this from the reference [deg]: the loop diverged (`armsim run` sets
    /// [`DIVERGENCE_DEG`]). None: no such check.
    pub max_deviation_deg: Option<f64>,
    /// End time [s] instead of the scenario's duration.
    pub stop: Option<f64>,
    /// Gains instead of the scenario's.
    pub gains: Option<Gains>,
    /// Elbow damping [N m s/rad] instead of the scenario's.
    pub elbow_damping: Option<f64>,
    /// The lower arm instead of the scenario's.
    pub lower_arm: Option<LowerArm>,
    /// The elbow instead of the scenario's.
    pub elbow: Option<ElbowJoint>,
    /// Mesh files of the deformable lower arm: the folder and the interval [s]
    /// (`report::mesh`; nothing is written for the rigid arm).
    pub mesh: Option<(std::path::PathBuf, f64)>,
    /// Time the FE step's phases: the summary gets `fe_profile` (`armsim bench`).
    pub profile: bool,
    /// The FE engine (default) or the elbow angle as the one coordinate
    /// (`armsim run --integrator reduced`: rigid lower arm, revolute elbow).
    pub integrator: Integrator,
    /// Show a bar of the simulated time on stderr (`armsim run`; drawn only when
    /// stderr is a terminal): a deformable run takes minutes.
    pub progress: bool,
    /// The controller FMU: wait at most this long for any one FMI call
    /// (`--fmu-timeout`; `cosim::fmi::InstanceOptions::call_timeout`).
    pub fmu_timeout: Option<std::time::Duration>,
}

impl Default for ClosedLoopOptions {
    fn default() -> Self {
        ClosedLoopOptions {
            controller: ControllerChoice::InProcess,
            macro_step: 1e-3,
            fe_dt: 1e-4,
            fe_dt_force: None,
            max_deviation_deg: None,
            stop: None,
            gains: None,
            elbow_damping: None,
            lower_arm: None,
            elbow: None,
            mesh: None,
            profile: false,
            integrator: Integrator::Fe,
            progress: false,
            fmu_timeout: None,
        }
    }
}

/// The controller parameters of a scenario on this arm: Table 2 time constants and
/// a_min, the scenario's gains and c_e, the arm's M_f, M_e and balanced c_f.
pub fn controller_params(arm: &ArmModel, s: &ClosedLoopScenario) -> controller::Params {
    let cap = arm.capacities(s.extensor_cocontraction);
    controller::Params {
        kp: s.gains.kp,
        ki: s.gains.ki,
        kd: s.gains.kd,
        m_f: cap.m_f,
        m_e: cap.m_e,
        c_f: cap.c_f,
        c_e: s.extensor_cocontraction,
        ..controller::Params::default()
    }
}

fn make_link(
    choice: &ControllerChoice,
    params: controller::Params,
    stop: f64,
    inputs: LinkInputs,
    fmu_timeout: Option<std::time::Duration>,
) -> Result<Box<dyn ControllerLink>, ScenarioError> {
    match choice {
        ControllerChoice::InProcess => InProcessController::new(params, 0.0, inputs)
            .map(|c| Box::new(c) as Box<dyn ControllerLink>)
            .map_err(|m| ScenarioError::Options(format!("controller parameters: {m}"))),
        ControllerChoice::Fmu(path) => crate::cosim::fmu_link::FmuController::with_timeout(
            path,
            &params,
            0.0,
            stop,
            inputs,
            fmu_timeout,
        )
        .map(|c| Box::new(c) as Box<dyn ControllerLink>)
        .map_err(ScenarioError::Controller),
    }
}

/// The master's divergence check: the bound and, as the likely cause, the gains;
/// none without feedback (all gains 0: the arm falls or swings freely by design).
fn divergence_check(s: &ClosedLoopScenario, opts: &ClosedLoopOptions) -> Option<(f64, String)> {
    let g = s.gains;
    let feedback = g.kp != 0.0 || g.ki != 0.0 || g.kd != 0.0;
    opts.max_deviation_deg.filter(|_| feedback).map(|deg| {
        (
            deg.to_radians(),
            format!(
                "the controller gains (kp {}, ki {}, kd {}) make the loop unstable",
                g.kp, g.ki, g.kd
            ),
        )
    })
}

/// Runs a closed-loop scenario.
pub fn run(
    arm: &ArmModel,
    s: &ClosedLoopScenario,
    opts: &ClosedLoopOptions,
) -> Result<RunResult, ScenarioError> {
    run_with(arm, s, opts, |p| p)
}

/// [`run`], with the controller parameters of the scenario passed through `adjust`
/// before they are set (studies of the law itself, e.g. its delay).
pub fn run_with(
    arm: &ArmModel,
    s: &ClosedLoopScenario,
    opts: &ClosedLoopOptions,
    adjust: impl FnOnce(controller::Params) -> controller::Params,
) -> Result<RunResult, ScenarioError> {
    let s = &ClosedLoopScenario {
        gains: opts.gains.unwrap_or(s.gains),
        elbow_damping_nms_per_rad: opts.elbow_damping.unwrap_or(s.elbow_damping_nms_per_rad),
        lower_arm: opts.lower_arm.unwrap_or(s.lower_arm),
        elbow_joint: opts.elbow.unwrap_or(s.elbow_joint),
        ..s.clone()
    };
    s.validate().map_err(ScenarioError::Options)?;
    let id = s.id.unwrap_or(0);
    let stop = opts.stop.unwrap_or(s.duration_s);
    let theta0 = arm.theta0();
    let reference = s.reference_deg.map_or(theta0, f64::to_radians);
    let params = adjust(controller_params(arm, s));
    let inputs = LinkInputs {
        elbow_angle: theta0,
        elbow_angle_reference: reference,
    };
    let mut link = make_link(
        &opts.controller,
        params.clone(),
        stop,
        inputs,
        opts.fmu_timeout,
    )?;
    // The FE arm starts with the controller's initial activations, so t = 0 is
    // consistent on both sides.
    let out0 = link
        .outputs()
        .map_err(|m| ScenarioError::Controller(m.to_string()))?;
    let fe = fe_model::build(
        arm,
        &FeArmOptions {
            drive: ElbowDrive::Free {
                initial_angle: theta0,
            },
            hand_mass: s.hand_mass,
            gravity: s.load == ClosedLoopLoad::Gravity,
            rig: (s.load == ClosedLoopLoad::Pulse).then(|| VolunteerRig {
                pulse_peak: s.pulse_peak_n,
                pulse_duration: s.pulse_duration_s,
                pulse_start: s.pulse_start_s,
                ..VolunteerRig::default()
            }),
            flexor_activation: out0.flexor_activation,
            extensor_activation: out0.extensor_activation,
            elbow_damping: s.elbow_damping_nms_per_rad,
            dt_max: opts.fe_dt,
            dt_force: opts.fe_dt_force,
            lower_arm: match &s.deformable_arm {
                Some(p) => LowerArmModel::Deformable(Box::new(p.clone())),
                None => s.lower_arm.fe_model(),
            },
            elbow: s.elbow_joint.fe_model(s.contact_elbow.as_ref()),
            ..FeArmOptions::default()
        },
    )?;
    let mut mesh = run_output::mesh_writer(&fe, opts.mesh.as_ref())?;
    let bar = run_output::simulated_time_bar(stop, opts.progress);
    let mut damper_switched = false;
    let tr = master::run_observed(
        &fe,
        link.as_mut(),
        &MasterOptions {
            macro_step: opts.macro_step,
            stop,
            reference,
            profile: opts.profile,
            integrator: opts.integrator,
            max_deviation: divergence_check(s, opts),
        },
        &mut |sim| {
            run_output::show_time(&bar, sim.time());
            if let Some(t_off) = s.elbow_damper_off_at_s {
                // At the first macro-step boundary at or after t_off (within
                // round-off of the boundaries' times); the sample there was taken
                // with the damper still on.
                if !damper_switched && sim.time() >= t_off - 1e-9 {
                    sim.set_elbow_damping(0.0).map_err(|e| e.to_string())?;
                    damper_switched = true;
                }
            }
            match (mesh.as_mut(), sim.fe()) {
                (Some(w), Some(sim)) => w.observe(sim).map_err(|e| e.to_string()),
                _ => Ok(()),
            }
        },
    )
    .map_err(|e| ScenarioError::Master { id, source: e })?;
    bar.finish_and_clear();
    let summary = summarize(arm, s, opts, &params, &link.describe(), stop, &tr);
    let stopped = tr
        .stopped
        .as_ref()
        .map(|st| format!("stopped early: {}", st.message));
    Ok(RunResult {
        stopped,
        id,
        load_case: s.load_case.clone(),
        // A Table 3 row keeps the paper's setup (reports show it beside the run's
        // `lower_arm`); a scenario file describes itself.
        kind: s
            .id
            .and_then(lookup)
            .map(|row| row.kind)
            .filter(|k| matches!(k, Kind::ClosedLoop { .. }))
            .unwrap_or(Kind::ClosedLoop {
                load: s.load,
                gains: s.gains,
                paper_lower_arm: s.lower_arm,
                paper_elbow: s.elbow_joint,
                added_mass_kg: if s.hand_mass {
                    arm.data().lower_arm.hand_mass.mass_kg
                } else {
                    0.0
                },
            }),
        muscle_names: arm.muscles().iter().map(|m| m.name.clone()).collect(),
        trace: to_trace(arm, tr),
        summary,
    })
}

/// The closed-loop trace in the common [`Trace`] form; the elbow moment is
/// Σ F_i·r_i(θ) of the muscles (moment arms from the arm model) plus the joint
/// spring's and the elbow damper's moments, as the engine's joint applied them.
fn to_trace(arm: &ArmModel, tr: ClosedLoopTrace) -> Trace {
    let muscle_moment = muscle_moment(arm, &tr.muscle_force, &tr.angle);
    let moment: Vec<f64> = muscle_moment
        .iter()
        .zip(&tr.joint_moment)
        .zip(&tr.damper_moment)
        .map(|((m, j), d)| m + j + d)
        .collect();
    Trace {
        element_moment: moment.clone(),
        moment,
        time: tr.time,
        moment_angle: tr.angle.clone(),
        angle: tr.angle,
        angular_velocity: tr.angular_velocity,
        joint_moment: tr.joint_moment,
        flexor_activation: tr.flexor_activation,
        extensor_activation: tr.extensor_activation,
        muscle_force: tr.muscle_force,
        muscle_length: Vec::new(),
        steps: tr.fe_steps,
        wall_time_s: tr.wall_time_s,
        max_energy_drift: tr.energy_drift_max,
        closed_loop: Some(super::ClosedLoopColumns {
            moment_demand: tr.moment_demand,
            flexor_excitation: tr.flexor_excitation,
            extensor_excitation: tr.extensor_excitation,
            rig_spring_force: tr.rig_spring_force,
            damper_moment: tr.damper_moment,
        }),
        stopped: tr.stopped,
        elbow: tr.elbow,
    }
}

fn arg_extreme(values: &[f64], max: bool) -> usize {
    let mut best = 0;
    for (i, v) in values.iter().enumerate() {
        if (max && *v > values[best]) || (!max && *v < values[best]) {
            best = i;
        }
    }
    best
}

fn summarize(
    arm: &ArmModel,
    s: &ClosedLoopScenario,
    opts: &ClosedLoopOptions,
    params: &controller::Params,
    link: &str,
    stop: f64,
    tr: &ClosedLoopTrace,
) -> Map<String, Value> {
    let mut m = Map::new();
    let deg: Vec<f64> = tr.angle.iter().map(|a| a.to_degrees()).collect();
    m.insert("id".into(), json!(s.id));
    m.insert("load_case".into(), json!(s.load_case));
    m.insert("load".into(), json!(s.load));
    m.insert("duration_s".into(), json!(stop));
    // A run the FE model ended early (an inverted element, a non-finite state) keeps
    // its history up to there; the figures below are over that part.
    m.insert("complete".into(), json!(tr.stopped.is_none()));
    if let Some(st) = &tr.stopped {
        m.insert("stopped_at_s".into(), json!(st.time));
        m.insert("stopped_by".into(), json!(st.message));
    }
    m.insert("lower_arm".into(), json!(s.lower_arm));
    if let Some(p) = &s.deformable_arm {
        m.insert("deformable_arm".into(), json!(p));
    }
    m.insert("elbow_joint".into(), json!(s.elbow_joint));
    if let Some(p) = &s.contact_elbow {
        m.insert("contact_elbow".into(), json!(p));
    }
    m.insert("hand_mass".into(), json!(s.hand_mass));
    m.insert("controller".into(), json!(link));
    m.insert(
        "integrator".into(),
        json!(match opts.integrator {
            Integrator::Fe => "fe",
            Integrator::Reduced => "reduced",
        }),
    );
    m.insert(
        "gains".into(),
        json!({"kp": s.gains.kp, "ki": s.gains.ki, "kd": s.gains.kd}),
    );
    m.insert("extensor_cocontraction".into(), json!(params.c_e));
    m.insert("flexor_cocontraction".into(), round(params.c_f, 6));
    m.insert("flexor_capacity_nm".into(), round(params.m_f, 4));
    m.insert("extensor_capacity_nm".into(), round(params.m_e, 4));
    m.insert(
        "elbow_damping_nms_per_rad".into(),
        json!(s.elbow_damping_nms_per_rad),
    );
    m.insert(
        "elbow_damper".into(),
        json!(
            elbow_damper_label(s.elbow_damping_nms_per_rad, s.elbow_damper_off_at_s)
                .unwrap_or_else(|| "none".into())
        ),
    );
    if let Some(t) = s.elbow_damper_off_at_s {
        m.insert("elbow_damper_off_at_s".into(), json!(t));
    }
    m.insert(
        "reference_angle_deg".into(),
        round(s.reference_deg.unwrap_or(arm.theta0().to_degrees()), 6),
    );
    m.insert("initial_angle_deg".into(), round(deg[0], 6));
    match s.load {
        ClosedLoopLoad::Gravity => {
            let i = arg_extreme(&deg, false);
            m.insert("min_angle_deg".into(), round(deg[i], 4));
            m.insert("time_of_min_s".into(), round(tr.time[i], 6));
        }
        ClosedLoopLoad::Pulse => {
            let i = arg_extreme(&deg, true);
            m.insert("peak_angle_deg".into(), round(deg[i], 4));
            m.insert("time_of_peak_s".into(), round(tr.time[i], 6));
            m.insert("peak_excursion_deg".into(), round(deg[i] - deg[0], 4));
            m.insert("pulse_peak_n".into(), json!(s.pulse_peak_n));
            m.insert("pulse_duration_s".into(), json!(s.pulse_duration_s));
            m.insert("pulse_start_s".into(), json!(s.pulse_start_s));
        }
    }
    m.insert(
        "final_angle_deg".into(),
        round(*deg.last().unwrap_or(&f64::NAN), 4),
    );
    let peak = |v: &[f64]| v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    m.insert(
        "peak_flexor_activation".into(),
        round(peak(&tr.flexor_activation), 6),
    );
    m.insert(
        "peak_extensor_activation".into(),
        round(peak(&tr.extensor_activation), 6),
    );
    m.insert("macro_step_s".into(), json!(opts.macro_step));
    m.insert("macro_steps".into(), json!(tr.macro_steps));
    m.insert("fe_steps".into(), json!(tr.fe_steps));
    m.insert("steps".into(), json!(tr.fe_steps));
    m.insert("fe_dt_max_s".into(), json!(opts.fe_dt));
    // To the microsecond: a run of the rigid arm in reduced coordinates takes
    // about 2 ms, which 0.1 ms would resolve to ±2 %.
    m.insert("wall_time_s".into(), round(tr.wall_time_s, 6));
    m.insert("fe_time_s".into(), round(tr.fe_time_s, 6));
    m.insert("controller_time_s".into(), round(tr.controller_time_s, 6));
    m.insert("output_time_s".into(), round(tr.output_time_s, 6));
    if let Some(p) = &tr.fe_profile {
        m.insert(
            "fe_profile".into(),
            serde_json::to_value(p).unwrap_or(Value::Null),
        );
    }
    m.insert(
        "real_time_factor".into(),
        round(stop / tr.wall_time_s.max(1e-12), 2),
    );
    m.insert(
        "energy_balance_error_max".into(),
        json!(tr.energy_balance_error_max),
    );
    m.insert("energy_drift_max".into(), json!(tr.energy_drift_max));
    if let Some(e) = &tr.elbow {
        m.extend(e.summary());
    }
    m
}
