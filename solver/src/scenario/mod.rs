//! Table 3's simulations on the FE arm ([`crate::arm::fe_model`]) and their figures
//! of merit: [`run`] dispatches a Table 3 id to its kind — [`passive`] (1–4),
//! [`isometric`] (5–13), [`isokinetic`] (14–25), [`closed_loop`] (26–34) — which
//! share the open-loop driver [`prescribed`] and the trace analysis [`analysis`].
//! [`oscillation`] drives a small sinusoidal turn about the elbow with the muscles
//! off and fits the dynamic stiffness and damping of the lower arm and the passive
//! muscles (not a Table 3 row; it reads the drive's reaction without I·θ̈, see there).
//!
//! The open-loop runs prescribe the lower arm's rotation about the elbow axis (the
//! engine's `prescribed_rotation` motion), set the group activations once per 1 ms
//! sample (as a co-simulation master would), and read the **elbow moment** from the
//! engine's constraint reaction on the driven lower arm:
//!
//! M(t) = I_axis·θ̈(t) − n·R_p(t)
//!
//! with R_p the reaction moment of the prescribed motion about the axis point p, n
//! the axis and I_axis the lower arm's inertia about it. For a body turning about a
//! fixed axis n·dH_p/dt = I_axis·θ̈, so M is the moment that the muscles and the
//! joint spring exert on the lower arm (flexion positive) — what a dynamometer at
//! the wrist measures. Gravity is off in 1–25, so nothing else acts. The reaction
//! belongs to the start of the engine's last step (`Body::reaction_time`): each
//! sample's moment is 1 step (0.1 ms by default) older than its angle and forces.
//!
//! Definitions of the summary keys are in `docs/armsim.md`.

pub mod analysis;
pub mod closed_loop;
mod isokinetic;
mod isometric;
pub mod oscillation;
pub mod parameters;
mod passive;
mod prescribed;
pub mod profile;
mod run_output;
pub mod table3;

use serde_json::{json, Map, Value};

use crate::arm::fe_model::FeArmError;
use crate::arm::ArmModel;
use crate::fe::SimError;
pub use analysis::{
    hysteresis_loop_area, neutral_and_stiffness, quasi_static_curve, rate_dependent_moment,
    StiffnessFit,
};
pub use closed_loop::{ClosedLoopOptions, ClosedLoopScenario, ControllerChoice};
pub use isometric::isometric_reference;
pub use oscillation::{run_oscillation, OscillationOptions, OscillationRun};
pub use prescribed::run_prescribed;
pub use profile::{Profile, Schedule};
pub use table3::{
    lookup, ClosedLoopLoad, Contraction, Direction, ElbowJoint, Gains, Kind, LowerArm, TABLE3,
};

/// Activation of a muscle group that is not switched on in an open-loop run: none at
/// all. The passive simulations 1–4 run "without any muscle activation" (docs/model.md
/// §7), so only the parallel elastic and damping parts act; the isometric and
/// isokinetic runs hold their inactive group, and measure their passive baseline,
/// at the same level. (a_min = 0.005 bounds the controller's activation dynamics,
/// docs/model.md §4.4; no open-loop run has a controller.)
pub const NO_ACTIVATION: f64 = 0.0;
/// Ramp of the isokinetic speed at start and end [s]: short against the Table 3
/// durations (0.75–2.25 s), long enough that the drive's acceleration moment
/// (I·θ̈ ≤ 0.0324·2·1.9/0.1 ≈ 1.2 N m) stays small; it is removed anyway.
pub const ISOKINETIC_RAMP_S: f64 = 0.1;
/// Ramp of the activation from 0 to 1 [s].
pub const ACTIVATION_RAMP_S: f64 = 0.05;

/// Why a simulation could not be run.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("simulation {id} does not exist (Table 3 has 1–34)")]
    NoSuchSimulation { id: u32 },
    #[error("{}: {message}", path.display())]
    File {
        path: std::path::PathBuf,
        message: String,
    },
    #[error("controller: {0}")]
    Controller(String),
    #[error("simulation {id}: {source}")]
    Master {
        id: u32,
        #[source]
        source: crate::cosim::master::MasterError,
    },
    #[error("{0}")]
    FeArm(#[from] FeArmError),
    #[error("simulation {id}: {source}")]
    Sim {
        id: u32,
        #[source]
        source: SimError,
    },
    #[error("run options: {0}")]
    Options(String),
    /// A run that is not a Table 3 row (e.g. an oscillation), named by `what`.
    #[error("{what}: {source}")]
    Run {
        what: String,
        #[source]
        source: SimError,
    },
}

/// How to run.
#[derive(Clone, Debug, PartialEq)]
pub struct RunOptions {
    /// Explicit step [s] (upper bound; with a prescribed lower arm it is the step).
    pub dt: f64,
    /// Sampling interval of the time series and of the activation updates [s].
    pub sample_interval: f64,
    /// Scale of the simulated duration (1 = Table 3). Tests use shorter variants; a
    /// scaled isokinetic run keeps its speed and sweeps less.
    pub duration_scale: f64,
    /// Controller and macro step of the closed-loop simulations (26–32); their FE
    /// step bound is `dt` and their duration is scaled like the others.
    pub closed_loop: ClosedLoopOptions,
    /// The lower arm instead of Table 3's (None: the table's, rigid for 1–25 and
    /// 29–32, deformable for 26, 27 and 33).
    pub lower_arm: Option<LowerArm>,
    /// The elbow instead of Table 3's (None: the table's, the contact elbow for 28
    /// and 34, the hinge for the rest).
    pub elbow: Option<ElbowJoint>,
    /// Mesh files of a deformable lower arm, open loop or closed: the folder and the
    /// interval [s] (`report::mesh`; nothing for the rigid arm). A closed-loop row
    /// takes this, or else `closed_loop.mesh`.
    pub mesh: Option<(std::path::PathBuf, f64)>,
    /// Show a bar of the simulated time on stderr (`armsim run`), open loop or
    /// closed (a closed-loop row also shows it if `closed_loop.progress`).
    pub progress: bool,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            dt: 1e-4,
            sample_interval: 1e-3,
            duration_scale: 1.0,
            closed_loop: ClosedLoopOptions::default(),
            lower_arm: None,
            elbow: None,
            mesh: None,
            progress: false,
        }
    }
}

/// One sampled time series.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trace {
    pub time: Vec<f64>,
    /// θ [rad] (from the FE joint).
    pub angle: Vec<f64>,
    /// dθ/dt [rad/s] (FE joint, half-step value).
    pub angular_velocity: Vec<f64>,
    /// Elbow moment on the lower arm [N m], flexion positive: in the prescribed runs
    /// from the drive's reaction, I·θ̈ − n·R_p (`drive_reaction_moment_nm` in the CSV);
    /// in the closed loop the sum of the muscle, joint-spring and damper moments
    /// (`elbow_element_moment_nm`).
    pub moment: Vec<f64>,
    /// θ at the instant each moment sample belongs to [rad]. In the prescribed runs
    /// the moment comes from the reaction at the start of the engine's last step, so
    /// this is the drive's angle one step before `angle`; in the closed loop the
    /// moment is computed at the sample, so it equals `angle`.
    pub moment_angle: Vec<f64>,
    /// The joint spring's part of it [N m] (−M_spring(θ)).
    pub joint_moment: Vec<f64>,
    pub flexor_activation: Vec<f64>,
    pub extensor_activation: Vec<f64>,
    /// Per muscle (arm.json order), axial force [N].
    pub muscle_force: Vec<Vec<f64>>,
    /// Per muscle, element length [m].
    pub muscle_length: Vec<Vec<f64>>,
    pub steps: u64,
    pub wall_time_s: f64,
    /// Largest energy-balance drift reported by the engine during the run.
    pub max_energy_drift: f64,
    /// The elbow moment as the sum of its elements [N m]: Σ F_i·r_i(θ) of the
    /// muscles (moment arms from the arm model) plus the joint spring's moment (and
    /// in the closed loop the damper's). In the closed loop it is `moment`; in the
    /// prescribed runs it is the second measure beside the drive's reaction, which
    /// on the deformable lower arm also holds what the flesh across the elbow (the
    /// sleeve) exerts and what the flesh's lag behind the driven patch adds.
    pub element_moment: Vec<f64>,
    /// Why an open-loop run stopped before its end, if it did (the FE model failed:
    /// an inverted element, a non-finite state); the samples above run up to there.
    pub stopped: Option<crate::cosim::master::Stopped>,
    /// The controller's side of a closed-loop run.
    pub closed_loop: Option<ClosedLoopColumns>,
    /// The contact elbow's samples (out-of-plane motion, contacts, ligaments), when
    /// the arm has one: columns written after the others, figures in the summary.
    pub elbow: Option<crate::arm::contact_elbow::record::ElbowRecorder>,
}

/// What a closed-loop run records besides the open-loop columns (one value per sample).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ClosedLoopColumns {
    /// u [N m].
    pub moment_demand: Vec<f64>,
    pub flexor_excitation: Vec<f64>,
    pub extensor_excitation: Vec<f64>,
    /// Hand–handle spring force [N], with the volunteer rig.
    pub rig_spring_force: Option<Vec<f64>>,
    /// The elbow damper's moment −D·θ̇ on the lower arm [N m] (part of `moment`).
    pub damper_moment: Vec<f64>,
}

/// A finished simulation: its time series, summary and main curve.
#[derive(Clone, Debug)]
pub struct RunResult {
    pub id: u32,
    pub load_case: String,
    pub kind: Kind,
    pub muscle_names: Vec<String>,
    pub trace: Trace,
    /// Summary (JSON object, SI unless the key says otherwise).
    pub summary: Map<String, Value>,
    /// Why the run stopped before its end, if it did (the trace and summary cover
    /// the time up to there; the summary says `"complete": false`).
    pub stopped: Option<String>,
}

pub(crate) fn round(x: f64, digits: i32) -> Value {
    let f = 10f64.powi(digits);
    json!((x * f).round() / f)
}

/// What every open-loop kind needs to run one Table 3 row.
#[derive(Clone, Copy)]
pub(crate) struct OpenLoopRun<'a> {
    pub arm: &'a ArmModel,
    pub id: u32,
    /// Simulated time [s] (Table 3's, scaled by `opts.duration_scale`).
    pub duration: f64,
    pub opts: &'a RunOptions,
}

/// Runs Table 3 simulation `id` (1–25).
pub fn run(arm: &ArmModel, id: u32, opts: &RunOptions) -> Result<RunResult, ScenarioError> {
    let sim = lookup(id).ok_or(ScenarioError::NoSuchSimulation { id })?;
    if !(opts.duration_scale.is_finite() && opts.duration_scale > 0.0 && opts.duration_scale <= 1.0)
    {
        return Err(ScenarioError::Options(format!(
            "duration scale {} must be in (0, 1]",
            opts.duration_scale
        )));
    }
    let duration = sim.duration_s * opts.duration_scale;
    let row = OpenLoopRun {
        arm,
        id,
        duration,
        opts,
    };
    let mut summary = Map::new();
    summary.insert("id".into(), json!(id));
    summary.insert("load_case".into(), json!(sim.load_case));
    summary.insert("duration_s".into(), json!(duration));
    if !matches!(sim.kind, Kind::ClosedLoop { .. }) {
        // The open-loop rows run on the rigid lower arm unless told otherwise.
        summary.insert(
            "lower_arm".into(),
            json!(opts.lower_arm.unwrap_or(LowerArm::Rigid)),
        );
        summary.insert(
            "elbow_joint".into(),
            json!(opts.elbow.unwrap_or(ElbowJoint::Revolute)),
        );
    }
    let trace = match sim.kind {
        Kind::ClosedLoop { .. } => {
            let scenario = ClosedLoopScenario::table3(id)?;
            let cl = ClosedLoopOptions {
                fe_dt: opts.dt,
                stop: Some(
                    opts.closed_loop
                        .stop
                        .unwrap_or(scenario.duration_s * opts.duration_scale),
                ),
                lower_arm: opts.lower_arm.or(opts.closed_loop.lower_arm),
                elbow: opts.elbow.or(opts.closed_loop.elbow),
                mesh: opts.mesh.clone().or_else(|| opts.closed_loop.mesh.clone()),
                progress: opts.progress || opts.closed_loop.progress,
                ..opts.closed_loop.clone()
            };
            return closed_loop::run(arm, &scenario, &cl);
        }
        Kind::Passive {
            turn_deg,
            muscle_damping,
            ..
        } => passive::run(&row, turn_deg, muscle_damping, &mut summary)?,
        Kind::Isometric { angle_deg } => isometric::run(&row, angle_deg, &mut summary)?,
        Kind::Isokinetic {
            group,
            contraction,
            speed,
        } => isokinetic::run(&row, group, contraction, speed, &mut summary)?,
    };
    summary.insert("steps".into(), json!(trace.steps));
    summary.insert("wall_time_s".into(), round(trace.wall_time_s, 4));
    summary.insert("dt_s".into(), json!(opts.dt));
    summary.insert("max_energy_drift".into(), json!(trace.max_energy_drift));
    if let Some(e) = &trace.elbow {
        summary.extend(e.summary());
    }
    // A run the FE model ended early keeps the samples up to there (its figures of
    // merit are of that part only) and says so.
    summary.insert("complete".into(), json!(trace.stopped.is_none()));
    if let Some(st) = &trace.stopped {
        summary.insert("stopped_at_s".into(), json!(st.time));
        summary.insert("stopped_by".into(), json!(st.message));
    }
    Ok(RunResult {
        id,
        load_case: sim.load_case.to_string(),
        kind: sim.kind,
        muscle_names: arm.muscles().iter().map(|m| m.name.clone()).collect(),
        stopped: trace
            .stopped
            .as_ref()
            .map(|st| format!("stopped early: {}", st.message)),
        trace,
        summary,
    })
}
