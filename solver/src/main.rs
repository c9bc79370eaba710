//! `armsim`: the arm model and Table 3's simulations from the command line.
//! See `docs/armsim.md`. Every error ends the process with a one-line message on
//! stderr (`armsim: ...`) and a non-zero exit code.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use clap::{Parser, Subcommand};
use serde_json::json;

use solver::arm::fe_model::{
    self, FeArm, FeArmOptions, LowerArmModel, JOINT_RANGE_DEG, JOINT_STIFFNESS,
    JOINT_STIFFNESS_OUTSIDE,
};
use solver::arm::{ArmModel, MuscleGroup};
use solver::fe::Simulation;
use solver::report::{self, compare};
use solver::scenario::closed_loop::ELBOW_DAMPER_NMS_PER_RAD;
use solver::scenario::{
    self, ClosedLoopOptions, ClosedLoopScenario, ControllerChoice, Gains, Kind, LowerArm,
    RunOptions, RunResult, ScenarioError,
};

/// Extensor co-contraction share of docs/model.md §4.3 (paper_tables.json `controller`).
const CO_CONTRACTION_EXTENSOR: f64 = 0.05;

#[derive(Parser, Debug)]
#[command(
    name = "armsim",
    version,
    about = "Active human arm model (Östh, Brolin & Happee 2012): the FE arm and Table 3's simulations",
    long_about = "Active human arm model (Östh, Brolin & Happee 2012): an explicit FE right arm with 12 \
                  Hill-type muscles. `armsim model` describes the arm; `armsim run <id>` runs one \
                  simulation of Table 3 into results/sim<id>/; `armsim matrix --sims 1-25` runs many \
                  in parallel and writes results/report.md."
)]
struct Cli {
    /// Arm geometry file to use instead of the bundled solver/data/arm.json.
    #[arg(long, global = true, value_name = "PATH")]
    arm: Option<PathBuf>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Print a JSON description of the arm model: muscles at 88°, lower-arm mass and
    /// inertia, the elbow joint, M_f, M_e and the balanced co-contraction.
    Model {
        /// The lower arm to describe: `deformable` adds the mesh (`mesh.*`) and gives
        /// the generated forearm's mass properties as the engine assembles them.
        #[arg(long, value_enum, default_value_t = LowerArmArg::Rigid)]
        lower_arm: LowerArmArg,
    },
    /// Run one simulation of Table 3 (1–27, 29–32) or a closed-loop scenario file into
    /// <out>/sim<id>/: timeseries.csv, summary.json, plot.png. Closed-loop
    /// simulations (26–32) load the controller FMU (--fmu) unless --in-process.
    Run {
        /// Simulation number (Table 3 id), or a closed-loop scenario JSON file
        /// (docs/closed-loop.md; written to <out>/<file stem>/).
        #[arg(value_name = "ID|FILE.json")]
        id: String,
        #[command(flatten)]
        common: RunArgs,
    },
    /// Time a closed-loop simulation through the FMU and in-process: real-time factor,
    /// FE steps, and the split of the wall time between FE and controller calls.
    Bench(BenchArgs),
    /// Run several simulations in parallel and write <out>/report.md with figures.
    Matrix {
        /// Simulations to run: a list of ids and ranges, e.g. `1-25` or `1,5-13,20`; the
        /// default is every implemented one (28 and 34 need the contact elbow; 26, 27
        /// and 33 run the deformable lower arm, minutes each).
        #[arg(long, value_name = "LIST", default_value = "1-27,29-33")]
        sims: String,
        /// Worker threads (default: the number of cores).
        #[arg(long, value_name = "N")]
        jobs: Option<usize>,
        /// Do not show a progress bar.
        #[arg(long)]
        quiet: bool,
        #[command(flatten)]
        common: RunArgs,
    },
    /// Simulate an FMI 2.0 co-simulation FMU on its own, like `fmpy simulate`:
    /// inputs from a CSV table, outputs to a CSV file (docs/cosim.md).
    Simulate(SimulateArgs),
    /// Drive a small elbow oscillation about 88° with the muscles off and fit the
    /// drive moment: dynamic stiffness and damping per frequency and lower arm, and
    /// the tissue's share (deformable − rigid). Writes <out>/oscillation.json and
    /// <out>/oscillation_traces.csv.
    Oscillate(OscillateArgs),
    /// Compare the elbow angle of two result folders (e.g. 33 against 32): each run's
    /// peak and final angle, the lag of B behind A and the RMS difference, and an
    /// overlay plot (docs/armsim.md, "armsim compare").
    Compare(CompareArgs),
}

#[derive(clap::Args, Debug)]
struct CompareArgs {
    /// Result folder A (`<out>/sim<id>/`, with timeseries.csv).
    a: PathBuf,
    /// Result folder B, sampled at the same times as A.
    b: PathBuf,
    /// Names of A and B in the output, as A,B (default: the folder names).
    #[arg(long, value_name = "A,B")]
    labels: Option<String>,
    /// The overlay plot to write.
    #[arg(long, value_name = "FILE.png", default_value = "overlay.png")]
    out: PathBuf,
    /// Title of the overlay plot.
    #[arg(long)]
    title: Option<String>,
}

fn cmd_compare(args: &CompareArgs) -> Result<(), String> {
    let folder = |p: &Path| {
        p.file_name().map_or(p.display().to_string(), |n| {
            n.to_string_lossy().into_owned()
        })
    };
    let (la, lb) = match &args.labels {
        Some(l) => match l.split_once(',') {
            Some((a, b)) if !a.is_empty() && !b.is_empty() && !b.contains(',') => {
                (a.to_string(), b.to_string())
            }
            _ => return Err(format!("--labels {l:?}: give two names, A,B")),
        },
        None => (folder(&args.a), folder(&args.b)),
    };
    let a = compare::read_run_dir(&args.a, &la).map_err(|e| e.to_string())?;
    let b = compare::read_run_dir(&args.b, &lb).map_err(|e| e.to_string())?;
    let c = compare::compare(&a, &b)?;
    println!(
        "{}",
        compare::ComparisonText {
            a: &a,
            b: &b,
            c: &c
        }
    );
    let title = args
        .title
        .clone()
        .unwrap_or_else(|| format!("{lb} against {la}"));
    compare::write_overlay(&args.out, &title, &a, &b).map_err(|e| e.to_string())?;
    println!("wrote {}", args.out.display());
    Ok(())
}

#[derive(clap::Args, Debug)]
struct BenchArgs {
    /// The closed-loop simulation to time (26, 27, 29–33; default 32).
    #[arg(value_name = "ID", conflicts_with = "sim")]
    id: Option<u32>,
    /// The same as ID.
    #[arg(long, value_name = "ID")]
    sim: Option<u32>,
    /// Runs per controller; the table shows the median.
    #[arg(long, value_name = "N", default_value_t = 5)]
    repeat: usize,
    /// End time [s] instead of the scenario's duration (a shortened run of the
    /// deformable arm).
    #[arg(long, value_name = "SECONDS")]
    stop: Option<f64>,
    /// The lower arm instead of Table 3's.
    #[arg(long, value_enum)]
    lower_arm: Option<LowerArmArg>,
    /// Time the in-process controller only (not the FMU).
    #[arg(long)]
    in_process: bool,
    #[command(flatten)]
    coupling: CouplingArgs,
}

/// How a closed-loop run couples the FE arm with the controller (`run`, `matrix`,
/// `bench`).
#[derive(clap::Args, Debug)]
struct CouplingArgs {
    /// Closed loop: the controller FMU (FMI 2.0 co-simulation).
    #[arg(
        long,
        value_name = "PATH",
        default_value = "dist/NeuromuscularController.fmu"
    )]
    fmu: PathBuf,
    /// Closed loop: macro (communication) step H [s].
    #[arg(long, value_name = "SECONDS", default_value_t = 1e-3)]
    macro_step: f64,
}

impl CouplingArgs {
    /// H, checked.
    fn macro_step(&self) -> Result<f64, String> {
        if self.macro_step.is_finite() && self.macro_step > 0.0 {
            Ok(self.macro_step)
        } else {
            Err(format!("--macro-step {}: must be > 0", self.macro_step))
        }
    }
}

#[derive(clap::Args, Debug)]
struct RunArgs {
    /// Output directory (one sim<id>/ folder per simulation inside).
    #[arg(long, value_name = "DIR", default_value = "results")]
    out: PathBuf,
    /// Explicit time step [s]; the lower arm is driven, so it sets the step.
    #[arg(long, value_name = "SECONDS", default_value_t = 1e-4)]
    dt: f64,
    /// Fraction of Table 3's duration to simulate, in (0, 1] (short variants).
    #[arg(long, value_name = "FRACTION", default_value_t = 1.0)]
    duration_scale: f64,
    #[command(flatten)]
    coupling: CouplingArgs,
    /// Closed loop: link the controller crate directly instead of loading the FMU.
    #[arg(long, conflicts_with = "fmu")]
    in_process: bool,
    /// Closed loop: PID gains instead of the scenario's, as kp,ki,kd.
    #[arg(long, value_name = "KP,KI,KD")]
    gains: Option<String>,
    /// Closed loop: end time [s] instead of the scenario's duration.
    #[arg(long, value_name = "SECONDS")]
    stop: Option<f64>,
    /// The lower arm instead of Table 3's (rigid for 1–25 and 29–32, deformable for
    /// 26, 27 and 33): one rigid body, or the generated FE forearm.
    #[arg(long, value_enum)]
    lower_arm: Option<LowerArmArg>,
    /// Deformable lower arm: write the deformed mesh to <out>/sim<id>/mesh/ (VTU files
    /// and mesh.pvd for ParaView) every SECONDS of simulated time; 0 = none.
    #[arg(long, value_name = "SECONDS", default_value_t = 0.01)]
    mesh_every: f64,
    /// Closed loop: linear elbow damping [N m s/rad] instead of the default 2.6
    /// (docs/closed-loop.md §3; 0 = docs/model.md §6's joint without it).
    #[arg(long, value_name = "NMS_PER_RAD")]
    elbow_damping: Option<f64>,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum LowerArmArg {
    Rigid,
    Deformable,
}

impl LowerArmArg {
    fn table3(self) -> LowerArm {
        match self {
            LowerArmArg::Rigid => LowerArm::Rigid,
            LowerArmArg::Deformable => LowerArm::Deformable,
        }
    }
}

impl RunArgs {
    fn options(&self) -> Result<RunOptions, String> {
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
                stop: self.stop,
                gains,
                elbow_damping: self.elbow_damping,
                lower_arm: self.lower_arm.map(LowerArmArg::table3),
                mesh: None,
                profile: false,
                progress: false,
            },
            lower_arm: self.lower_arm.map(LowerArmArg::table3),
            ..RunOptions::default()
        })
    }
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

fn load_arm(path: Option<&Path>) -> Result<ArmModel, String> {
    match path {
        Some(p) => ArmModel::load(p),
        None => ArmModel::bundled(),
    }
    .map_err(|e| e.to_string())
}

/// `armsim model`: the arm as JSON (SI units, angles in degrees where named).
fn model_json(arm: &ArmModel, lower_arm: LowerArmArg) -> Result<serde_json::Value, String> {
    let t0 = arm.theta0();
    let muscles: Vec<_> = arm
        .muscles()
        .iter()
        .enumerate()
        .map(|(i, m)| {
            json!({
                "name": m.name,
                "group": match m.group { MuscleGroup::Flexor => "flexor", MuscleGroup::Extensor => "extensor" },
                "pcsa_m2": m.pcsa_m2,
                "l_opt_m": m.l_opt_m,
                "c_sh": m.c_sh,
                "length_at_88_deg_m": arm.muscle_length(i, t0),
                "moment_arm_at_88_deg_m": arm.moment_arm(i, t0),
            })
        })
        .collect();
    let la = &arm.data().lower_arm;
    let (p, n) = arm.axis();
    let com = nalgebra::Vector3::from(la.com_m) - p;
    let caps = arm.capacities(CO_CONTRACTION_EXTENSOR);
    // docs/model.md §4 note: the elbow's intrinsic stiffness and damping at 88° with the
    // co-contraction activations, from the muscle law (no joint spring).
    let ss = arm.small_signal(t0, caps.c_f, caps.c_e);
    let mut lower_arm_json = json!({
        "body": "rigid (ulna, radius, hand)",
        "mass_kg": la.mass_kg,
        "com_distance_from_axis_m": (com - n * n.dot(&com)).norm(),
        "inertia_about_elbow_axis_kgm2": arm.lower_arm_inertia(false),
        "hand_mass_kg": la.hand_mass.mass_kg,
        "mass_with_hand_mass_kg": la.mass_kg + la.hand_mass.mass_kg,
        "inertia_about_elbow_axis_with_hand_mass_kgm2": arm.lower_arm_inertia(true),
    });
    let mut mesh_json = None;
    if lower_arm == LowerArmArg::Deformable {
        let (l, m) = deformable_lower_arm_json(arm)?;
        lower_arm_json = l;
        mesh_json = Some(m);
    }
    let mut v = json!({
        "reference_flexion_deg": t0.to_degrees(),
        "muscles": muscles,
        "lower_arm": lower_arm_json,
        "joint": {
            "type": "revolute",
            "axis_point_m": [p.x, p.y, p.z],
            "axis_direction": [n.x, n.y, n.z],
            "neutral_angle_deg": t0.to_degrees(),
            "range_deg": JOINT_RANGE_DEG,
            "stiffness_nm_per_rad": JOINT_STIFFNESS,
            "stiffness_outside_range_nm_per_rad": JOINT_STIFFNESS_OUTSIDE,
        },
        "capacities": {
            "angle_deg": caps.theta0.to_degrees(),
            "m_f_nm": caps.m_f,
            "m_e_nm": caps.m_e,
            "cocontraction_extensor": caps.c_e,
            "cocontraction_flexor_balanced": caps.c_f,
        },
        "small_signal_at_88_deg": {
            "flexor_activation": ss.flexor_activation,
            "extensor_activation": ss.extensor_activation,
            "muscle_stiffness_nm_per_rad": ss.stiffness,
            "damping_flexing_nms_per_rad": ss.damping_flexing,
            "damping_extending_nms_per_rad": ss.damping_extending,
            // The muscles' parallel damping D alone (in both directions of motion):
            // Σ D·PCSA·r²/l_opt.
            "parallel_damping_nms_per_rad": ss.flexor.damping_parallel + ss.extensor.damping_parallel,
        },
        // Not part of the muscle model: the closed loop's stand-in for the damping a
        // rigid arm lacks (docs/closed-loop.md §3).
        "closed_loop_elbow_damper": {
            "damping_nms_per_rad": ELBOW_DAMPER_NMS_PER_RAD,
            "in_the_paper": false,
            "used_in": "closed-loop runs with feedback (27, 29-32, scenario files); not in 26",
        },
    });
    if let Some(m) = mesh_json {
        v["mesh"] = m;
    }
    Ok(v)
}

/// The deformable lower arm's `lower_arm` keys (as the engine assembles the default
/// mesh, without and with the hand mass) and its `mesh` keys.
fn deformable_lower_arm_json(
    arm: &ArmModel,
) -> Result<(serde_json::Value, serde_json::Value), String> {
    let built = |hand_mass: bool| -> Result<(FeArm, Simulation), String> {
        let fe = fe_model::build(
            arm,
            &FeArmOptions {
                hand_mass,
                lower_arm: LowerArmModel::Deformable(Box::default()),
                ..FeArmOptions::default()
            },
        )
        .map_err(|e| e.to_string())?;
        let sim = Simulation::new(&fe.model).map_err(|e| e.to_string())?;
        Ok((fe, sim))
    };
    let (fe, mut sim) = built(false)?;
    let (fe_hand, sim_hand) = built(true)?;
    let (c, n) = (fe.axis_point, fe.axis);
    let without = fe.lower_arm_mass_properties(&sim);
    let with = fe_hand.lower_arm_mass_properties(&sim_hand);
    let d = fe.deformable.as_ref().expect("built deformable");
    let (dt, limiting) = sim.stable_dt().map_err(|e| e.to_string())?;
    let limiting = limiting.map(str::to_string);
    let quality = d.mesh.quality();
    let lower = json!({
        "body": "deformable (ulna and radius as beams between rigid slices, flesh as hexahedra, rigid hand)",
        "mass_kg": without.mass,
        "com_distance_from_axis_m": without.distance_from_axis(&c, &n),
        "inertia_about_elbow_axis_kgm2": without.about_axis(&c, &n),
        "hand_mass_kg": with.mass - without.mass,
        "mass_with_hand_mass_kg": with.mass,
        "inertia_about_elbow_axis_with_hand_mass_kgm2": with.about_axis(&c, &n),
    });
    let mesh = json!({
        "nodes": d.tissue_nodes.len(),
        "solid_elements": d.tissue_elements.len(),
        "other_elements": fe.model.elements.len() - d.tissue_elements.len(),
        "beam_elements": d.beam_elements.len(),
        "rigid_slices": d.slice_body.len(),
        "added_mass_kg": sim.added_mass(),
        // Selective mass scaling of the slices' rotations, about the elbow axis.
        "added_rotary_inertia_kgm2": d.slice_body.len() as f64 * d.mesh.slice_added_inertia,
        "stable_dt_s": dt,
        "stable_dt_limited_by": limiting,
        "min_scaled_jacobian": quality.min_scaled_jacobian,
        // The upper-arm sleeve (within the counts above): upper-arm flesh, fixed to
        // the humerus at its far end, not part of lower_arm.*.
        "sleeve_nodes": d.sleeve_nodes.len(),
        "sleeve_solid_elements": d.sleeve_elements.len(),
        "sleeve_mass_kg": d.mesh.sleeve.as_ref().map_or(0.0, |sl| sl.mass(&d.mesh.nodes, d.mesh.tissue_density)),
    });
    Ok((lower, mesh))
}

/// Parses `1-25`, `3`, `1,5-13,20` into ids (in order, without repeats).
fn parse_sims(spec: &str) -> Result<Vec<u32>, String> {
    let mut ids = Vec::new();
    for part in spec.split(',').map(str::trim) {
        let bad = || format!("--sims {spec:?}: {part:?} is not an id or a range like 1-25");
        let (a, b) = match part.split_once('-') {
            Some((a, b)) => (a.trim(), b.trim()),
            None => (part, part),
        };
        let a: u32 = a.parse().map_err(|_| bad())?;
        let b: u32 = b.parse().map_err(|_| bad())?;
        if a > b {
            return Err(format!("--sims {spec:?}: range {part:?} is empty"));
        }
        for id in a..=b {
            if !ids.contains(&id) {
                ids.push(id);
            }
        }
    }
    Ok(ids)
}

/// Fails before running anything if an id does not exist or is not implemented.
fn check_runnable(id: u32) -> Result<(), String> {
    match scenario::lookup(id) {
        None => Err(ScenarioError::NoSuchSimulation { id }.to_string()),
        Some(s) => match s.kind {
            Kind::ClosedLoop { .. } => ClosedLoopScenario::table3(id)
                .map(|_| ())
                .map_err(|e| e.to_string()),
            _ => Ok(()),
        },
    }
}

fn headline(r: &RunResult) -> String {
    let keys = [
        "neutral_angle_deg",
        "passive_stiffness_nm_per_rad",
        "max_flexion_moment_nm",
        "max_extension_moment_nm",
        "moment_at_90_nm",
        "ratio_to_isometric",
        "min_angle_deg",
        "time_of_min_s",
        "peak_angle_deg",
        "time_of_peak_s",
        "final_angle_deg",
        "controller",
        "wall_time_s",
        "steps",
    ];
    let mut parts: Vec<String> = keys
        .iter()
        .filter_map(|k| r.summary.get(*k).map(|v| format!("{k} = {v}")))
        .collect();
    // The closed loop's elbow damper is not in the paper: say so beside the result.
    match r.summary.get("elbow_damper").and_then(|v| v.as_str()) {
        Some("none") => parts.push("no elbow damper".into()),
        Some(label) => parts.push(label.to_string()),
        None => {}
    }
    parts.join(", ")
}

impl RunArgs {
    /// The options of one run whose results go to `dir`: with the mesh files in
    /// `dir/mesh` if asked for.
    fn options_into(&self, dir: &Path) -> Result<RunOptions, String> {
        let mut opts = self.options()?;
        if self.mesh_every > 0.0 {
            opts.mesh = Some((dir.join("mesh"), self.mesh_every));
        }
        Ok(opts)
    }
}

fn cmd_run(arm: &ArmModel, id: &str, args: &RunArgs) -> Result<(), String> {
    let (r, dir) = match id.parse::<u32>() {
        Ok(id) => {
            check_runnable(id)?;
            let dir = args.out.join(format!("sim{id}"));
            let mut opts = args.options_into(&dir)?;
            opts.progress = true;
            let r = scenario::run(arm, id, &opts).map_err(|e| e.to_string())?;
            (r, dir)
        }
        Err(_) if id.ends_with(".json") => {
            let path = Path::new(id);
            let sc = ClosedLoopScenario::from_json_file(path).map_err(|e| e.to_string())?;
            let stem = path
                .file_stem()
                .map_or("scenario".into(), |s| s.to_string_lossy().into_owned());
            let dir = args.out.join(stem);
            let opts = args.options_into(&dir)?;
            let cl = ClosedLoopOptions {
                progress: true,
                mesh: opts.mesh.clone(),
                stop: opts
                    .closed_loop
                    .stop
                    .or(Some(sc.duration_s * opts.duration_scale)),
                ..opts.closed_loop.clone()
            };
            let r = scenario::closed_loop::run(arm, &sc, &cl).map_err(|e| e.to_string())?;
            (r, dir)
        }
        Err(_) => {
            return Err(format!(
                "{id:?} is neither a simulation number (1–34) nor a scenario file (.json)"
            ))
        }
    };
    report::write_run_into(&dir, &r).map_err(|e| e.to_string())?;
    let name = match r.summary.get("id") {
        Some(serde_json::Value::Null) => format!("scenario ({})", r.load_case),
        _ => format!("simulation {} ({})", r.id, r.load_case),
    };
    if let Some(why) = &r.stopped {
        return Err(format!(
            "{name} {why}; wrote the history up to there to {} (summary.json: \"complete\": false)",
            dir.display()
        ));
    }
    println!("{name}: {}", headline(&r));
    println!(
        "wrote {} (timeseries.csv, summary.json, plot.png)",
        dir.display()
    );
    Ok(())
}

/// `armsim bench`: a markdown table on stdout.
fn cmd_bench(arm: &ArmModel, args: &BenchArgs) -> Result<(), String> {
    if args.repeat == 0 {
        return Err("--repeat 0: must be at least 1".into());
    }
    if let Some(t) = args.stop {
        if !(t.is_finite() && t > 0.0) {
            return Err(format!("--stop {t}: must be > 0"));
        }
    }
    let macro_step = args.coupling.macro_step()?;
    let id = args.id.or(args.sim).unwrap_or(32);
    let scenario = ClosedLoopScenario::table3(id).map_err(|e| e.to_string())?;
    let lower_arm = args.lower_arm.map(LowerArmArg::table3);
    let duration = args.stop.unwrap_or(scenario.duration_s);
    println!(
        "simulation {id} ({}, {} lower arm), {duration} s simulated, H = {} ms, median of {} runs\n",
        scenario.load_case,
        lower_arm.unwrap_or(scenario.lower_arm).name(),
        macro_step * 1e3,
        args.repeat
    );
    println!("| controller | wall (s) | real-time factor | FE steps | macro steps | FE (s) | controller calls (s) | output (s) | rest (s) | controller share |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let options = |controller, profile| ClosedLoopOptions {
        controller,
        macro_step,
        stop: args.stop,
        lower_arm,
        profile,
        ..ClosedLoopOptions::default()
    };
    let run =
        |opts: &ClosedLoopOptions| -> Result<serde_json::Map<String, serde_json::Value>, String> {
            let r = scenario::closed_loop::run(arm, &scenario, opts).map_err(|e| e.to_string())?;
            Ok(r.summary)
        };
    let mut controllers = vec![("in-process", ControllerChoice::InProcess)];
    if !args.in_process {
        controllers.insert(0, ("FMU", ControllerChoice::Fmu(args.coupling.fmu.clone())));
    }
    for (name, choice) in controllers {
        let opts = options(choice, false);
        let mut runs = Vec::new();
        for _ in 0..args.repeat {
            let summary = run(&opts)?;
            let get = |k: &str| summary.get(k).and_then(|v| v.as_f64()).unwrap_or(f64::NAN);
            runs.push([
                get("wall_time_s"),
                get("fe_time_s"),
                get("controller_time_s"),
                get("fe_steps"),
                get("macro_steps"),
                get("output_time_s"),
            ]);
        }
        runs.sort_by(|a, b| a[0].total_cmp(&b[0]));
        let m = runs[runs.len() / 2];
        println!(
            "| {name} | {:.4} | {} | {} | {} | {:.4} | {:.4} | {:.4} | {:.4} | {:.1} % |",
            m[0],
            real_time_factor(duration / m[0]),
            m[3],
            m[4],
            m[1],
            m[2],
            m[5],
            m[0] - m[1] - m[2] - m[5],
            100.0 * m[2] / m[0]
        );
    }
    // One more in-process run with the FE step's phases timed (apart from the runs
    // above: reading the clock per phase costs a few per cent of a rigid-arm step).
    let summary = run(&options(ControllerChoice::InProcess, true))?;
    let profile: solver::fe::StepProfile = summary
        .get("fe_profile")
        .cloned()
        .and_then(|v| serde_json::from_value(v).ok())
        .ok_or("the profiled run gave no fe_profile")?;
    print_step_split(&profile, rayon::current_num_threads());
    Ok(())
}

/// A real-time factor to three significant digits (the deformable arm runs at a few
/// thousandths of real time, the rigid one at tens).
fn real_time_factor(x: f64) -> String {
    if x >= 100.0 {
        format!("{x:.0}")
    } else if x >= 1.0 {
        format!("{x:.1}")
    } else {
        format!("{x:.3e}")
    }
}

/// The FE step's split by phase and the cost per element cycle of each kind.
fn print_step_split(p: &solver::fe::StepProfile, threads: usize) {
    let total = p.total_seconds();
    println!(
        "\nFE step, by phase (one profiled in-process run, {threads} threads): {} force evaluations, {} steps\n",
        p.force_evaluations, p.update.cycles
    );
    println!("| phase | wall (s) | share of FE | element cycles | ns per element cycle |");
    println!("|---|---|---|---|---|");
    let rows = [
        ("hexahedra", &p.solids),
        ("muscles", &p.muscles),
        ("springs and dampers", &p.discretes),
        ("beams", &p.beams),
        ("joints", &p.joints),
        ("loads", &p.loads),
        ("update: nodes, rigid bodies, checks (per step)", &p.update),
        ("engine output history (per row)", &p.output),
    ];
    for (name, phase) in rows {
        if phase.cycles == 0 {
            continue;
        }
        println!(
            "| {name} | {:.4} | {:.1} % | {} | {:.1} |",
            phase.seconds,
            100.0 * phase.seconds / total.max(1e-300),
            phase.cycles,
            phase.ns_per_cycle()
        );
    }
    let element_cycles = p.solids.cycles + p.muscles.cycles + p.discretes.cycles + p.beams.cycles;
    println!(
        "\nelement cycles per second: {:.3} million (all elements), {:.3} million (hexahedra)",
        element_cycles as f64 / total.max(1e-300) / 1e6,
        p.solids.cycles as f64 / total.max(1e-300) / 1e6
    );
}

fn cmd_matrix(
    arm: &ArmModel,
    sims: &str,
    jobs: Option<usize>,
    quiet: bool,
    args: &RunArgs,
) -> Result<(), String> {
    let ids = parse_sims(sims)?;
    for &id in &ids {
        check_runnable(id)?;
    }
    args.options()?; // checked before anything runs
    let threads = jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .clamp(1, ids.len().max(1));
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(ids.len() as u64)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} {msg}")
            .map_err(|e| e.to_string())?
            .progress_chars("=> "),
    );
    let next = AtomicUsize::new(0);
    let results = Mutex::new(Vec::new());
    let failures = Mutex::new(Vec::new());
    let started = Instant::now();
    // Longest first, so the last worker is not left with a 6 s run at the end.
    let mut order = ids.clone();
    order.sort_by(|a, b| {
        let d = |id: &u32| scenario::lookup(*id).map_or(0.0, |s| s.duration_s);
        d(b).total_cmp(&d(a))
    });
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::SeqCst);
                let Some(&id) = order.get(k) else { break };
                let outcome = args
                    .options_into(&args.out.join(format!("sim{id}")))
                    .and_then(|opts| scenario::run(arm, id, &opts).map_err(|e| e.to_string()))
                    .and_then(|r| {
                        report::write_run(&args.out, &r)
                            .map(|_| r)
                            .map_err(|e| e.to_string())
                    });
                match outcome {
                    Ok(r) => {
                        if let Some(why) = &r.stopped {
                            // Written (marked incomplete) and listed among the failures.
                            let msg = format!("{why} (history up to there written)");
                            bar.println(format!("armsim: simulation {id}: {msg}"));
                            failures
                                .lock()
                                .unwrap_or_else(|e| e.into_inner())
                                .push((id, msg));
                        } else {
                            bar.set_message(format!("sim {id} done"));
                        }
                        results.lock().unwrap_or_else(|e| e.into_inner()).push(r);
                    }
                    Err(msg) => {
                        bar.println(format!("armsim: simulation {id}: {msg}"));
                        failures
                            .lock()
                            .unwrap_or_else(|e| e.into_inner())
                            .push((id, msg));
                    }
                }
                bar.inc(1);
            });
        }
    });
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();
    let mut results = results.into_inner().unwrap_or_else(|e| e.into_inner());
    results.sort_by_key(|r| r.id);
    let failures = failures.into_inner().unwrap_or_else(|e| e.into_inner());
    report::markdown::write_report(&args.out, &results, &failures, wall, threads)
        .map_err(|e| e.to_string())?;
    let simulated: f64 = results
        .iter()
        .filter_map(|r| r.summary.get("duration_s").and_then(|v| v.as_f64()))
        .sum();
    println!(
        "{} simulations ({simulated:.2} s simulated) in {wall:.2} s wall on {threads} threads; wrote {}",
        results.len(),
        args.out.join("report.md").display()
    );
    if failures.is_empty() {
        Ok(())
    } else {
        Err(format!(
            "{} of {} simulations failed: {}",
            failures.len(),
            ids.len(),
            failures
                .iter()
                .map(|(id, _)| id.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ))
    }
}

// ---- armsim simulate (solver::cosim::simulate; docs/cosim.md) -------------------

#[derive(clap::Args, Debug)]
struct SimulateArgs {
    /// The FMI 2.0 co-simulation FMU (.fmu file).
    fmu: PathBuf,
    /// Stop time [s].
    #[arg(long, value_name = "SECONDS")]
    stop: f64,
    /// Communication step size [s].
    #[arg(long, value_name = "SECONDS")]
    step: f64,
    /// Start time [s] (default: the FMU's DefaultExperiment startTime, else 0).
    #[arg(long, value_name = "SECONDS")]
    start: Option<f64>,
    /// Input table: CSV with a header `time,<input names>`.
    #[arg(long, value_name = "CSV")]
    input: Option<PathBuf>,
    /// Set a parameter or input before initialization (repeatable).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    set: Vec<String>,
    /// Output CSV: `time,<outputs>`, one row at the start and after every step.
    #[arg(long, value_name = "CSV")]
    out: PathBuf,
    /// Switch the FMU's debug logging on and print its messages to stderr.
    #[arg(long)]
    log: bool,
}

fn cmd_simulate(args: &SimulateArgs) -> Result<(), String> {
    use solver::cosim::{fmi, simulate};
    let input = args
        .input
        .as_deref()
        .map(simulate::InputTable::read)
        .transpose()
        .map_err(|e| e.to_string())?;
    let fmu = fmi::Fmu::load(&args.fmu).map_err(|e| e.to_string())?;
    let options = simulate::SimulateOptions {
        start: args.start,
        stop: args.stop,
        step: args.step,
        input,
        set: args.set.clone(),
        log: args.log,
    };
    let s = simulate::simulate_to_file(&fmu, &options, &args.out).map_err(|e| e.to_string())?;
    eprintln!(
        "armsim simulate: {} from {} to {} s: {} steps, {} rows of {} outputs -> {} ({:.3} s wall, {} warnings)",
        s.model_name,
        s.start,
        s.stop,
        s.steps,
        s.rows,
        s.outputs.len(),
        args.out.display(),
        s.wall_time_s,
        s.warnings
    );
    Ok(())
}

// ---- end of armsim simulate ---------------------------------------------------------

// ---- armsim oscillate (solver::scenario::oscillation; docs/armsim.md) ---------------

#[derive(clap::Args, Debug)]
struct OscillateArgs {
    /// The lower arm; both if not given (rigid first), which also gives the
    /// tissue's share, deformable − rigid.
    #[arg(long, value_enum)]
    lower_arm: Option<LowerArmArg>,
    /// Frequencies [Hz], comma-separated.
    #[arg(long, value_name = "HZ,HZ,...", default_value = "1,2,5")]
    frequencies: String,
    /// Amplitude A of θ0 + A·sin(2πft) [deg].
    #[arg(
        long,
        value_name = "DEGREES",
        default_value_t = 2.0,
        allow_negative_numbers = true
    )]
    amplitude_deg: f64,
    /// Full cycles fitted after the ramp cycle.
    #[arg(long, value_name = "N", default_value_t = 1)]
    cycles: usize,
    /// Linear elbow damping [N m s/rad] (0 = docs/model.md §6's joint without it).
    #[arg(
        long,
        value_name = "NMS_PER_RAD",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    elbow_damping: f64,
    /// Output directory.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
}

/// `--frequencies 1,2,5`: each in (0, 50] Hz (20 samples a cycle at 1 ms), no repeats.
fn parse_frequencies(text: &str) -> Result<Vec<f64>, String> {
    let mut out: Vec<f64> = Vec::new();
    for part in text.split(',').map(str::trim) {
        let f: f64 = part
            .parse()
            .map_err(|_| format!("--frequencies {text:?}: {part:?} is not a number of Hz"))?;
        if !(f.is_finite() && f > 0.0 && f <= 50.0) {
            return Err(format!(
                "--frequencies {text:?}: {part} Hz must be in (0, 50] (20 samples a cycle at 1 ms)"
            ));
        }
        if !out.contains(&f) {
            out.push(f);
        }
    }
    Ok(out)
}

fn cmd_oscillate(arm: &ArmModel, args: &OscillateArgs) -> Result<(), String> {
    use scenario::oscillation::{run_oscillation, OscillationOptions};
    let frequencies = parse_frequencies(&args.frequencies)?;
    if !(args.amplitude_deg.is_finite() && args.amplitude_deg > 0.0 && args.amplitude_deg <= 20.0) {
        return Err(format!(
            "--amplitude-deg {}: must be in (0, 20]",
            args.amplitude_deg
        ));
    }
    if args.cycles == 0 {
        return Err("--cycles 0: must be at least 1".into());
    }
    if !(args.elbow_damping.is_finite() && args.elbow_damping >= 0.0) {
        return Err(format!(
            "--elbow-damping {}: must be >= 0",
            args.elbow_damping
        ));
    }
    let arms: Vec<LowerArm> = match args.lower_arm {
        Some(a) => vec![a.table3()],
        None => vec![LowerArm::Rigid, LowerArm::Deformable],
    };
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let json_path = args.out.join("oscillation.json");
    let csv_path = args.out.join("oscillation_traces.csv");
    let mut csv = String::from(
        "lower_arm,frequency_hz,time_s,reaction_time_s,angle_rad,velocity_rad_per_s,\
         acceleration_rad_per_s2,drive_moment_nm,fe_joint_angle_rad,external_work_j,\
         engine_damping_energy_j\n",
    );
    let name = |a: LowerArm| match a {
        LowerArm::Rigid => "rigid",
        LowerArm::Deformable => "deformable",
    };
    let started = Instant::now();
    let mut runs = Vec::new();
    let n_runs = arms.len() * frequencies.len();
    for &lower_arm in &arms {
        for &f in &frequencies {
            let opts = OscillationOptions {
                lower_arm,
                frequency_hz: f,
                amplitude: args.amplitude_deg.to_radians(),
                cycles: args.cycles,
                elbow_damping: args.elbow_damping,
                ..OscillationOptions::default()
            };
            eprintln!(
                "armsim oscillate: run {}/{n_runs}: {} lower arm at {f} Hz, {} s simulated ...",
                runs.len() + 1,
                name(lower_arm),
                opts.duration()
            );
            let r = run_oscillation(arm, &opts).map_err(|e| e.to_string())?;
            eprintln!(
                "armsim oscillate: {} at {f} Hz: k_dyn = {:.4} N m/rad, c = {:.4} N m s/rad, \
                 R² = {:.5} ({} steps, {:.1} s wall)",
                name(lower_arm),
                r.fit.dynamic_stiffness,
                r.fit.damping,
                r.fit.r_squared,
                r.trace.steps,
                r.trace.wall_time_s
            );
            let t = &r.trace;
            for i in 0..t.time.len() {
                csv.push_str(&format!(
                    "{},{f},{},{},{},{},{},{},{},{},{}\n",
                    name(lower_arm),
                    t.time[i],
                    t.reaction_time[i],
                    t.angle[i],
                    t.velocity[i],
                    t.acceleration[i],
                    t.drive_moment[i],
                    t.joint_angle[i],
                    t.external_work[i],
                    t.engine_damping_energy[i]
                ));
            }
            runs.push(r);
            // Rewritten after every run, so a long deformable series leaves what
            // is finished.
            let doc = oscillation_json(arm, args, &runs, name);
            let text = serde_json::to_string_pretty(&doc).map_err(|e| e.to_string())?;
            std::fs::write(&json_path, text + "\n")
                .map_err(|e| format!("{}: {e}", json_path.display()))?;
            std::fs::write(&csv_path, &csv).map_err(|e| format!("{}: {e}", csv_path.display()))?;
        }
    }
    println!("| lower arm | f (Hz) | k_dyn (N m/rad) | c (N m s/rad) | k, I = I_rigid (N m/rad) | R² | wall (s) |");
    println!("|---|---|---|---|---|---|---|");
    for r in &runs {
        println!(
            "| {} | {} | {:.4} | {:.4} | {:.4} | {:.5} | {:.1} |",
            name(r.options.lower_arm),
            r.options.frequency_hz,
            r.fit.dynamic_stiffness,
            r.fit.damping,
            r.stiffness_with_rigid_inertia(),
            r.fit.r_squared,
            r.trace.wall_time_s
        );
    }
    println!(
        "{n_runs} runs in {:.1} s wall; wrote {} and {}",
        started.elapsed().as_secs_f64(),
        json_path.display(),
        csv_path.display()
    );
    Ok(())
}

/// oscillation.json: the runs, the line k_dyn = k − I·ω² per lower arm, and the
/// tissue's share per frequency where both arms ran.
fn oscillation_json(
    arm: &ArmModel,
    args: &OscillateArgs,
    runs: &[scenario::OscillationRun],
    name: impl Fn(LowerArm) -> &'static str,
) -> serde_json::Value {
    let r4 = |x: f64, d: i32| {
        let f = 10f64.powi(d);
        json!((x * f).round() / f)
    };
    let mut across = serde_json::Map::new();
    for a in [LowerArm::Rigid, LowerArm::Deformable] {
        let pts: Vec<(f64, f64)> = runs
            .iter()
            .filter(|r| r.options.lower_arm == a)
            .map(|r| (r.motion.omega(), r.fit.dynamic_stiffness))
            .collect();
        if pts.len() >= 2 {
            if let Some((k, i)) = scenario::oscillation::stiffness_and_inertia(&pts) {
                across.insert(
                    name(a).into(),
                    json!({"stiffness_nm_per_rad": r4(k, 5), "inertia_kgm2": r4(i, 7), "frequencies": pts.len()}),
                );
            }
        }
    }
    let mut share = Vec::new();
    for d in runs
        .iter()
        .filter(|r| r.options.lower_arm == LowerArm::Deformable)
    {
        if let Some(r) = runs.iter().find(|r| {
            r.options.lower_arm == LowerArm::Rigid
                && r.options.frequency_hz == d.options.frequency_hz
        }) {
            share.push(json!({
                "frequency_hz": d.options.frequency_hz,
                "dynamic_stiffness_nm_per_rad": r4(d.fit.dynamic_stiffness - r.fit.dynamic_stiffness, 5),
                "damping_nms_per_rad": r4(d.fit.damping - r.fit.damping, 6),
                "stiffness_with_rigid_inertia_nm_per_rad": r4(d.stiffness_with_rigid_inertia() - r.stiffness_with_rigid_inertia(), 5),
                // −Δk_dyn/ω²: the inertia the tissue would add if it added no stiffness.
                "apparent_added_inertia_kgm2": r4(-(d.fit.dynamic_stiffness - r.fit.dynamic_stiffness) / d.motion.omega().powi(2), 7),
            }));
        }
    }
    let share_across = match (across.get("deformable"), across.get("rigid")) {
        (Some(d), Some(r)) => {
            let g = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap_or(f64::NAN);
            json!({
                "stiffness_nm_per_rad": r4(g(d, "stiffness_nm_per_rad") - g(r, "stiffness_nm_per_rad"), 5),
                "inertia_kgm2": r4(g(d, "inertia_kgm2") - g(r, "inertia_kgm2"), 7),
            })
        }
        _ => serde_json::Value::Null,
    };
    json!({
        "center_deg": arm.theta0().to_degrees(),
        "amplitude_deg": args.amplitude_deg,
        "ramp_cycles": 1,
        "cycles_fitted": args.cycles,
        "activation": scenario::NO_ACTIVATION,
        "elbow_damping_nms_per_rad": args.elbow_damping,
        "gravity": false,
        "definitions": {
            "drive_moment": "n·R_p, the moment the prescribed drive applies to the driven body about the elbow axis (flexion positive)",
            "fit": "least squares of M_d = M0 + k_dyn·(θ − θ0) + c·θ̇ over the fitted cycles",
            "dynamic_stiffness_nm_per_rad": "k_dyn = k − I·ω², in phase with θ − θ0",
            "damping_nms_per_rad": "c, in phase with θ̇",
            "stiffness_with_rigid_inertia_nm_per_rad": "k_dyn + I_rigid·ω², I_rigid the rigid lower arm's inertia about the axis",
            "across_frequencies": "the line k_dyn = k − I·ω² through every frequency of a lower arm",
            "tissue_share": "deformable − rigid: the passive muscles, the joint spring and the elbow damper are the same in both",
        },
        "runs": runs.iter().map(|r| serde_json::Value::Object(r.summary())).collect::<Vec<_>>(),
        "across_frequencies": across,
        "tissue_share": share,
        "tissue_share_across_frequencies": share_across,
    })
}

// ---- end of armsim oscillate --------------------------------------------------------

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        // Any FMU on its own: no arm needed.
        Command::Simulate(args) => cmd_simulate(args),
        Command::Compare(args) => cmd_compare(args),
        command => load_arm(cli.arm.as_deref()).and_then(|arm| match command {
            Command::Model { lower_arm } => model_json(&arm, *lower_arm)
                .and_then(|v| serde_json::to_string_pretty(&v).map_err(|e| e.to_string()))
                .map(|s| println!("{s}")),
            Command::Run { id, common } => cmd_run(&arm, id, common),
            Command::Bench(args) => cmd_bench(&arm, args),
            Command::Matrix {
                sims,
                jobs,
                quiet,
                common,
            } => cmd_matrix(&arm, sims, *jobs, *quiet, common),
            Command::Oscillate(args) => cmd_oscillate(&arm, args),
            Command::Simulate(_) | Command::Compare(_) => unreachable!("handled above"),
        }),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(msg) => {
            // One line: the messages of solver::arm and solver::fe have none inside.
            eprintln!("armsim: {}", msg.replace('\n', " "));
            ExitCode::FAILURE
        }
    }
}
