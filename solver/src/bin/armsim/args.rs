//! The argument groups several commands share: a run's options (`RunArgs`), the
//! closed-loop coupling (`CouplingArgs`) and the choice of lower arm (`LowerArmArg`).

use std::path::{Path, PathBuf};
use std::time::Duration;

use serde_json::{json, Value};

use solver::arm::ArmModel;
use solver::cosim::plant::Integrator;

use solver::scenario::{
    ClosedLoopOptions, ControllerChoice, ElbowJoint, Gains, LowerArm, RunOptions,
};

/// How a closed-loop run couples the FE arm with the controller (`run`, `matrix`,
/// `bench`).
#[derive(clap::Args, Debug)]
pub(crate) struct CouplingArgs {
    /// Closed loop: the controller FMU (FMI 2.0 co-simulation).
    #[arg(
        long,
        value_name = "PATH",
        default_value = "dist/NeuromuscularController.fmu"
    )]
    pub(crate) fmu: PathBuf,
    /// Closed loop: macro (communication) step H [s].
    #[arg(long, value_name = "SECONDS", default_value_t = 1e-3)]
    macro_step: f64,
    /// Closed loop: wait at most SECONDS for any one call of the controller FMU
    /// (fmi2Instantiate included); a call that does not return stops the run,
    /// which writes its history so far. Default: no limit.
    #[arg(long, value_name = "SECONDS")]
    fmu_timeout: Option<f64>,
}

/// `--fmu-timeout SECONDS`, checked: a positive, finite number of seconds.
pub(crate) fn fmu_timeout(seconds: Option<f64>) -> Result<Option<Duration>, String> {
    seconds
        .map(|s| {
            Duration::try_from_secs_f64(s)
                .ok()
                .filter(|d| !d.is_zero())
                .ok_or_else(|| format!("--fmu-timeout {s}: must be a number of seconds > 0"))
        })
        .transpose()
}

impl CouplingArgs {
    /// The time limit of one FMU call, checked.
    pub(crate) fn fmu_timeout(&self) -> Result<Option<Duration>, String> {
        fmu_timeout(self.fmu_timeout)
    }

    /// H, checked.
    pub(crate) fn macro_step(&self) -> Result<f64, String> {
        if self.macro_step.is_finite() && self.macro_step > 0.0 {
            Ok(self.macro_step)
        } else {
            Err(format!("--macro-step {}: must be > 0", self.macro_step))
        }
    }
}

#[derive(clap::Args, Debug)]
pub(crate) struct RunArgs {
    /// Output directory (one sim<id>/ folder per simulation inside).
    #[arg(long, value_name = "DIR", default_value = "results")]
    pub(crate) out: PathBuf,
    /// Explicit time step [s]; the lower arm is driven, so it sets the step.
    #[arg(long, value_name = "SECONDS", default_value_t = 1e-4)]
    dt: f64,
    /// Closed loop: force every FE step to SECONDS, stable or not (to see what a step
    /// above the stable one does: the run stops, naming the step as the cause).
    #[arg(long, value_name = "SECONDS")]
    force_dt: Option<f64>,
    /// Closed loop: stop when the elbow angle is more than DEG from the reference
    /// (the loop diverged); 0 = no such check. Runs without feedback are not checked.
    #[arg(long, value_name = "DEG", default_value_t = solver::scenario::closed_loop::DIVERGENCE_DEG)]
    max_deviation: f64,
    /// Fraction of Table 3's duration to simulate, in (0, 1] (short variants).
    #[arg(long, value_name = "FRACTION", default_value_t = 1.0)]
    duration_scale: f64,
    #[command(flatten)]
    coupling: CouplingArgs,
    /// Closed loop: link the controller crate directly instead of loading the FMU.
    #[arg(long, conflicts_with = "fmu")]
    in_process: bool,
    /// Closed loop: how the arm is integrated. `fe`: the explicit FE engine (every
    /// body free, the elbow a penalty joint, steps of at most --dt). `reduced`: the
    /// elbow angle as the one coordinate, steps set by stability alone (rigid lower
    /// arm and revolute elbow only; --dt does not apply).
    #[arg(long, value_enum, default_value_t = IntegratorArg::Fe)]
    integrator: IntegratorArg,
    /// Closed loop: PID gains instead of the scenario's, as kp,ki,kd.
    #[arg(long, value_name = "KP,KI,KD")]
    gains: Option<String>,
    /// Closed loop: end time [s] instead of the scenario's duration.
    #[arg(long, value_name = "SECONDS")]
    stop: Option<f64>,
    #[command(flatten)]
    arm: ArmChoiceArgs,
    /// Deformable lower arm: write the deformed mesh to <out>/sim<id>/mesh/ (VTU files
    /// and mesh.pvd for ParaView) every SECONDS of simulated time; 0 = none.
    #[arg(long, value_name = "SECONDS", default_value_t = 0.01)]
    mesh_every: f64,
    /// Closed loop: linear elbow damping [N m s/rad] instead of the default 2.6
    /// (docs/closed-loop.md §3; 0 = docs/model.md §6's joint without it).
    #[arg(long, value_name = "NMS_PER_RAD")]
    elbow_damping: Option<f64>,
}

/// The parts of the arm a run may take instead of Table 3's (`run`, `matrix`, `bench`).
#[derive(clap::Args, Debug)]
pub(crate) struct ArmChoiceArgs {
    /// The lower arm instead of Table 3's (rigid for 1–25 and 29–32, deformable for
    /// 26–28, 33 and 34): one rigid body, or the generated FE forearm.
    #[arg(long, value_enum)]
    lower_arm: Option<LowerArmArg>,
    /// The elbow instead of Table 3's (the contact elbow for 28 and 34, the hinge
    /// for the rest): a revolute joint, or bones in contact held by ligaments.
    #[arg(long, value_enum)]
    elbow: Option<ElbowArg>,
}

impl ArmChoiceArgs {
    pub(crate) fn lower_arm(&self) -> Option<LowerArm> {
        self.lower_arm.map(LowerArmArg::table3)
    }
    pub(crate) fn elbow(&self) -> Option<ElbowJoint> {
        self.elbow.map(ElbowArg::table3)
    }
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum IntegratorArg {
    Fe,
    Reduced,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum LowerArmArg {
    Rigid,
    Deformable,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum ElbowArg {
    Revolute,
    Contact,
}

impl ElbowArg {
    pub(crate) fn table3(self) -> ElbowJoint {
        match self {
            ElbowArg::Revolute => ElbowJoint::Revolute,
            ElbowArg::Contact => ElbowJoint::Contact,
        }
    }
}

impl LowerArmArg {
    pub(crate) fn table3(self) -> LowerArm {
        match self {
            LowerArmArg::Rigid => LowerArm::Rigid,
            LowerArmArg::Deformable => LowerArm::Deformable,
        }
    }
}

impl RunArgs {
    pub(crate) fn options(&self) -> Result<RunOptions, String> {
        if !(self.dt.is_finite() && self.dt > 0.0 && self.dt <= 1e-3) {
            return Err(format!(
                "--dt {}: must be in (0, 1e-3] s (the 1 ms sampling interval)",
                self.dt
            ));
        }
        if !(self.duration_scale > 0.0 && self.duration_scale <= 1.0) {
            return Err(format!(
                "--duration-scale {}: must be in (0, 1]",
                self.duration_scale
            ));
        }
        let macro_step = self.coupling.macro_step()?;
        if let Some(t) = self.stop {
            if !(t.is_finite() && t > 0.0) {
                return Err(format!("--stop {t}: must be > 0"));
            }
        }
        if !(self.mesh_every.is_finite() && self.mesh_every >= 0.0) {
            return Err(format!("--mesh-every {}: must be >= 0", self.mesh_every));
        }
        if let Some(d) = self.elbow_damping {
            if !(d.is_finite() && d >= 0.0) {
                return Err(format!("--elbow-damping {d}: must be >= 0"));
            }
        }
        let gains = self.gains.as_deref().map(parse_gains).transpose()?;
        let fmu_timeout = self.coupling.fmu_timeout()?;
        if let Some(dt) = self.force_dt {
            if !(dt.is_finite() && dt > 0.0 && dt <= 1e-3) {
                return Err(format!("--force-dt {dt}: must be in (0, 1e-3] s"));
            }
        }
        if !(self.max_deviation.is_finite() && self.max_deviation >= 0.0) {
            return Err(format!(
                "--max-deviation {}: must be >= 0",
                self.max_deviation
            ));
        }
        Ok(RunOptions {
            dt: self.dt,
            duration_scale: self.duration_scale,
            closed_loop: ClosedLoopOptions {
                controller: if self.in_process {
                    ControllerChoice::InProcess
                } else {
                    ControllerChoice::Fmu(self.coupling.fmu.clone())
                },
                macro_step,
                fe_dt: self.dt,
                fe_dt_force: self.force_dt,
                max_deviation_deg: (self.max_deviation > 0.0).then_some(self.max_deviation),
                stop: self.stop,
                gains,
                elbow_damping: self.elbow_damping,
                lower_arm: self.arm.lower_arm(),
                elbow: self.arm.elbow(),
                mesh: None,
                profile: false,
                integrator: match self.integrator {
                    IntegratorArg::Fe => Integrator::Fe,
                    IntegratorArg::Reduced => Integrator::Reduced,
                },
                progress: false,
                fmu_timeout,
            },
            lower_arm: self.arm.lower_arm(),
            elbow: self.arm.elbow(),
            ..RunOptions::default()
        })
    }

    /// What a run's results depend on besides its id, as its summary records it
    /// (`run_options`): `armsim matrix --resume` keeps a finished run only if this
    /// is what it was run with. The arm is recorded by a hash of its data (a
    /// changed `--arm` file is another arm); `--fmu-timeout`, which changes no
    /// result, is not recorded, nor is what the FMU file holds (its path is).
    pub(crate) fn record(&self, arm: &ArmModel) -> Value {
        let (lower_arm, elbow) = (self.arm.lower_arm, self.arm.elbow);
        json!({
            "armsim_version": env!("CARGO_PKG_VERSION"),
            "arm_fnv1a64": arm_hash(arm),
            "dt_s": self.dt,
            "duration_scale": self.duration_scale,
            "controller": if self.in_process {
                json!("in-process")
            } else {
                json!({ "fmu": self.coupling.fmu.display().to_string() })
            },
            "macro_step_s": self.coupling.macro_step,
            "gains": self.gains,
            "stop_s": self.stop,
            "lower_arm": lower_arm.map(|a| format!("{a:?}").to_lowercase()),
            "elbow": elbow.map(|e| format!("{e:?}").to_lowercase()),
            "mesh_every_s": self.mesh_every,
            "elbow_damping_nms_per_rad": self.elbow_damping,
            "integrator": format!("{:?}", self.integrator).to_lowercase(),
        })
    }

    /// The options of one run whose results go to `dir`: with the mesh files in
    /// `dir/mesh` if asked for.
    pub(crate) fn options_into(&self, dir: &Path) -> Result<RunOptions, String> {
        let mut opts = self.options()?;
        if self.mesh_every > 0.0 {
            opts.mesh = Some((dir.join("mesh"), self.mesh_every));
        }
        Ok(opts)
    }
}

/// FNV-1a (64 bit) of the arm's data as JSON, in hex: a fingerprint that tells two
/// arms apart (not a cryptographic hash; nothing here is adversarial).
fn arm_hash(arm: &ArmModel) -> String {
    let text = serde_json::to_string(arm.data()).unwrap_or_default();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// `--gains kp,ki,kd`.
fn parse_gains(text: &str) -> Result<Gains, String> {
    let bad = || format!("--gains {text:?}: expected three numbers kp,ki,kd (e.g. 34,97,1.5)");
    let v: Vec<f64> = text
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| bad())?;
    match v[..] {
        [kp, ki, kd] if v.iter().all(|g| g.is_finite()) => Ok(Gains { kp, ki, kd }),
        _ => Err(bad()),
    }
}
