//! `armsim oscillate`: the elbow's dynamic stiffness and damping from a driven small
//! oscillation (solver::scenario::oscillation; docs/armsim.md).

use std::path::PathBuf;
use std::time::Instant;

use serde_json::json;

use solver::arm::ArmModel;
use solver::io::{remove_stale_temporaries, write_atomic};
use solver::scenario::{self, LowerArm};

use crate::args::LowerArmArg;

#[derive(clap::Args, Debug)]
pub(crate) struct OscillateArgs {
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

pub(crate) fn cmd_oscillate(arm: &ArmModel, args: &OscillateArgs) -> Result<(), String> {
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
    remove_stale_temporaries(&args.out).map_err(|e| e.to_string())?;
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
            // Atomically, so a run killed while writing leaves the previous pair.
            write_atomic(&json_path, (text + "\n").as_bytes()).map_err(|e| e.to_string())?;
            write_atomic(&csv_path, csv.as_bytes()).map_err(|e| e.to_string())?;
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
