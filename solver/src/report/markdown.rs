//! `results/report.md`: the figures of the simulations of Table 3 next to the paper's
//! targets (1–25) and setup (26–32).

use std::fmt::Write as _;
use std::path::Path;

use serde_json::Value;

use super::compare;
use super::plot::{self, Plot, Series};
use super::ReportError;
use crate::arm::MuscleGroup;
use crate::scenario::{quasi_static_curve, Contraction, Direction, Kind, RunResult};

/// Paper targets (docs/model.md §7, `paper_tables.json` `calibration_targets`).
pub const TARGET_FLEXION: (f64, f64) = (68.8, 100.0);
pub const TARGET_EXTENSION: (f64, f64) = (38.6, 90.0);

/// A "+" marker at (angle, moment) drawn as one polyline (a line series of one point
/// would draw nothing).
fn cross(x: f64, y: f64) -> Vec<(f64, f64)> {
    let (dx, dy) = (1.5, 1.5);
    vec![(x - dx, y), (x + dx, y), (x, y), (x, y + dy), (x, y - dy)]
}

/// One cell of a figures table: how a run's summary shows one figure.
type Cell = Box<dyn Fn(&RunResult) -> String>;

fn num(r: &RunResult, key: &str) -> Option<f64> {
    r.summary.get(key).and_then(Value::as_f64)
}

fn fmt(x: Option<f64>, digits: usize) -> String {
    x.map_or("—".into(), |v| format!("{v:.digits$}"))
}

/// Writes the figures (PNG, beside the report) and `report.md` into `out`.
/// `failures` lists the simulations that did not run, with their message.
pub fn write_report(
    out: &Path,
    results: &[RunResult],
    failures: &[(u32, String)],
    total_wall_s: f64,
    threads: usize,
) -> Result<(), ReportError> {
    // What a killed matrix left half-written (never under a final name).
    crate::io::remove_stale_temporaries(out)?;
    let mut md = String::new();
    let _ = writeln!(md, "# armsim: simulations of Table 3\n");
    let _ = writeln!(
        md,
        "Simulations on the FE arm (12 Hill muscles; the rigid lower arm, or the deformable one \
         where a run says so: 26–28, 33 and 34 by default; the revolute elbow, or the contact \
         elbow where a run says so: 28 and 34 by default), \
         written by `armsim matrix`. Per simulation: `sim<id>/timeseries.csv`, `summary.json`, `plot.png`. \
         Definitions: `docs/armsim.md`.\n"
    );
    let steps: u64 = results
        .iter()
        .filter_map(|r| r.summary.get("steps").and_then(Value::as_u64))
        .sum();
    let sim_time: f64 = results.iter().filter_map(|r| num(r, "duration_s")).sum();
    let _ = writeln!(
        md,
        "{} simulations, {:.2} s simulated, {steps} explicit steps, wall time {total_wall_s:.2} s on {threads} threads.\n",
        results.len(),
        sim_time
    );
    if !failures.is_empty() {
        let _ = writeln!(md, "## Failed\n");
        for (id, msg) in failures {
            let _ = writeln!(md, "- simulation {id}: {msg}");
        }
        md.push('\n');
    }

    // --- passive ------------------------------------------------------------
    let passive: Vec<&RunResult> = results
        .iter()
        .filter(|r| matches!(r.kind, Kind::Passive { .. }))
        .collect();
    if !passive.is_empty() {
        // One panel per direction, each with its loop with D and with D = 0, every
        // moment against the angle at its own instant.
        let loop_of = |r: &RunResult| -> Vec<(f64, f64)> {
            r.trace
                .moment_angle
                .iter()
                .map(|a| a.to_degrees())
                .zip(r.trace.moment.iter().cloned())
                .collect()
        };
        let panels: Vec<Plot> = [
            (Direction::Flexion, "flexion 88° → 140° → 88°"),
            (Direction::Extension, "extension 88° → 25° → 88°"),
        ]
        .into_iter()
        .filter_map(|(dir, what)| {
            let series: Vec<Series> = passive
                .iter()
                .filter(|r| matches!(r.kind, Kind::Passive { direction, .. } if direction == dir))
                .map(|r| {
                    let d = matches!(
                        r.kind,
                        Kind::Passive {
                            muscle_damping: true,
                            ..
                        }
                    );
                    Series::new(
                        format!("sim {} ({})", r.id, if d { "with D" } else { "D = 0" }),
                        loop_of(r),
                    )
                })
                .collect();
            (!series.is_empty()).then(|| Plot {
                title: format!("passive {what}, no activation: the loop with and without D"),
                x_label: "elbow flexion angle [deg]".into(),
                y_label: "elbow moment [N m] (flexion +)".into(),
                series,
            })
        })
        .collect();
        plot::write_png_panels(&out.join("passive_moment_angle.png"), &panels)?;
        let _ = writeln!(
            md,
            "## Passive (simulations 1–4)\n\nNo muscle activation: only the parallel elastic and damping \
             parts of the muscles and the joint spring act (docs/model.md §7).\n\n![passive](passive_moment_angle.png)\n"
        );
        // The four figures side by side, with D and with D = 0.
        let column = |dir: Direction, damping: bool| {
            passive.iter().copied().find(|r| {
                matches!(r.kind, Kind::Passive { direction, muscle_damping, .. }
                    if direction == dir && muscle_damping == damping)
            })
        };
        let columns = [
            (Direction::Flexion, true),
            (Direction::Flexion, false),
            (Direction::Extension, true),
            (Direction::Extension, false),
        ]
        .map(|(d, m)| column(d, m));
        let head = |c: &Option<&RunResult>, label: &str| match c {
            Some(r) => format!("{label} (sim {})", r.id),
            None => format!("{label} (not run)"),
        };
        let _ = writeln!(
            md,
            "| figure | {} | {} | {} | {} |\n|---|---|---|---|---|",
            head(&columns[0], "flexion, with D"),
            head(&columns[1], "flexion, D = 0"),
            head(&columns[2], "extension, with D"),
            head(&columns[3], "extension, D = 0"),
        );
        let neutral = |r: &RunResult| match num(r, "neutral_angle_deg") {
            Some(x) => format!("{x:.2}"),
            None => "not reached".into(),
        };
        let stiffness = |key: &'static str| {
            move |r: &RunResult| {
                format!(
                    "{} (at {}°)",
                    fmt(num(r, key), 3),
                    fmt(num(r, "stiffness_angle_deg"), 1)
                )
            }
        };
        let value =
            |key: &'static str, digits: usize| move |r: &RunResult| fmt(num(r, key), digits);
        let rows: [(&str, Cell); 7] = [
            ("neutral angle (deg)", Box::new(neutral)),
            (
                "passive stiffness (N m/rad)",
                Box::new(stiffness("passive_stiffness_nm_per_rad")),
            ),
            (
                "muscles' part (N m/rad)",
                Box::new(stiffness("passive_stiffness_muscles_nm_per_rad")),
            ),
            (
                "static-law estimate (N m/rad)",
                Box::new(value("passive_stiffness_arm_model_nm_per_rad", 3)),
            ),
            (
                "hysteresis loop area (J)",
                Box::new(|r: &RunResult| {
                    num(r, "hysteresis_loop_area_j").map_or("—".into(), |a| format!("{a:.3e}"))
                }),
            ),
            (
                "moment at the turn (N m)",
                Box::new(value("moment_at_turn_nm", 3)),
            ),
            ("wall (s)", Box::new(value("wall_time_s", 2))),
        ];
        for (label, cell) in rows {
            let cells: Vec<String> = columns
                .iter()
                .map(|c| c.map_or("—".into(), &cell))
                .collect();
            let _ = writeln!(md, "| {label} | {} |", cells.join(" | "));
        }
        let _ = writeln!(
            md,
            "\nThe paper gives no passive numbers; the joint spring alone is 0.6 N m/rad inside 25°–130° and 60 N m/rad beyond \
             (docs/model.md §6). The stiffness is at the neutral angle, or, where a run does not reach it, at the end of its \
             range nearest to it. The loop area is −∮M dθ, the work the drive does per cycle (docs/armsim.md).\n"
        );
        // Quasi-static curves, for the hysteresis.
        let mut qs = Vec::new();
        for r in &passive {
            let c = quasi_static_curve(&r.trace);
            qs.push(Series::new(
                format!("sim {} (mean of both ways)", r.id),
                c.iter().map(|p| (p.0, p.1)).collect(),
            ));
        }
        plot::write_png(
            &out.join("passive_quasi_static.png"),
            &Plot {
                title: "passive moment, mean of outbound and return".into(),
                x_label: "elbow flexion angle [deg]".into(),
                y_label: "elbow moment [N m] (flexion +)".into(),
                series: qs,
            },
        )?;
        let _ = writeln!(md, "![passive quasi-static](passive_quasi_static.png)\n");
    }

    // --- isometric ------------------------------------------------------------
    let mut iso: Vec<&RunResult> = results
        .iter()
        .filter(|r| matches!(r.kind, Kind::Isometric { .. }))
        .collect();
    iso.sort_by(|a, b| {
        num(a, "angle_deg")
            .unwrap_or(0.0)
            .total_cmp(&num(b, "angle_deg").unwrap_or(0.0))
    });
    if !iso.is_empty() {
        let pts = |key: &str| -> Vec<(f64, f64)> {
            iso.iter()
                .filter_map(|r| Some((num(r, "angle_deg")?, num(r, key)?)))
                .collect()
        };
        plot::write_png(
            &out.join("isometric_moment_angle.png"),
            &Plot {
                title: "maximum isometric active moment (sims 5–13)".into(),
                x_label: "elbow flexion angle [deg]".into(),
                y_label: "moment [N m]".into(),
                series: vec![
                    Series::new("flexion (FE)", pts("max_flexion_moment_nm")),
                    Series::new("extension (FE)", pts("max_extension_moment_nm")),
                    Series::new(
                        "flexion (static law, arm model)",
                        pts("arm_model_flexion_capacity_nm"),
                    ),
                    Series::new(
                        "extension (static law, arm model)",
                        pts("arm_model_extension_capacity_nm"),
                    ),
                    Series::new(
                        "paper: flexion 68.8 N m at 100°",
                        cross(TARGET_FLEXION.1, TARGET_FLEXION.0),
                    ),
                    Series::new(
                        "paper: extension 38.6 N m at 90°",
                        cross(TARGET_EXTENSION.1, TARGET_EXTENSION.0),
                    ),
                ],
            },
        )?;
        let _ = writeln!(
            md,
            "## Isometric (simulations 5–13)\n\n![isometric](isometric_moment_angle.png)\n"
        );
        let _ = writeln!(
            md,
            "| sim | angle (deg) | flexion (N m) | extension (N m) | passive (N m) | paper target | wall (s) |\n|---|---|---|---|---|---|---|"
        );
        for r in &iso {
            let a = num(r, "angle_deg").unwrap_or(f64::NAN);
            let target = if a == TARGET_FLEXION.1 {
                format!("flexion {} N m (±5 %)", TARGET_FLEXION.0)
            } else if a == TARGET_EXTENSION.1 {
                format!("extension {} N m (±5 %)", TARGET_EXTENSION.0)
            } else {
                String::new()
            };
            let _ = writeln!(
                md,
                "| {} | {a:.0} | {} | {} | {} | {target} | {} |",
                r.id,
                fmt(num(r, "max_flexion_moment_nm"), 2),
                fmt(num(r, "max_extension_moment_nm"), 2),
                fmt(num(r, "passive_moment_nm"), 3),
                fmt(num(r, "wall_time_s"), 2)
            );
        }
        let peak = |key: &str| {
            iso.iter()
                .filter_map(|r| Some((num(r, "angle_deg")?, num(r, key)?)))
                .max_by(|a, b| a.1.total_cmp(&b.1))
        };
        if let (Some(f), Some(e)) = (
            peak("max_flexion_moment_nm"),
            peak("max_extension_moment_nm"),
        ) {
            let _ = writeln!(
                md,
                "\nPeaks over the 10° grid: flexion {:.2} N m at {:.0}° (paper {} N m at {}°), extension {:.2} N m at {:.0}° (paper {} N m at {}°).\n",
                f.1, f.0, TARGET_FLEXION.0, TARGET_FLEXION.1, e.1, e.0, TARGET_EXTENSION.0, TARGET_EXTENSION.1
            );
        }
    }

    // --- isokinetic -------------------------------------------------------------
    let kin: Vec<&RunResult> = results
        .iter()
        .filter(|r| matches!(r.kind, Kind::Isokinetic { .. }))
        .collect();
    if !kin.is_empty() {
        let mut series = Vec::new();
        for group in [MuscleGroup::Flexor, MuscleGroup::Extensor] {
            for c in [Contraction::Concentric, Contraction::Eccentric] {
                let mut pts: Vec<(f64, f64)> = kin
                    .iter()
                    .filter(|r| matches!(r.kind, Kind::Isokinetic { group: g, contraction: cc, .. } if g == group && cc == c))
                    .filter_map(|r| Some((num(r, "speed_rad_per_s")?, num(r, "ratio_to_isometric")?)))
                    .collect();
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                pts.insert(0, (0.0, 1.0));
                series.push(Series::new(format!("{group:?} {c:?}").to_lowercase(), pts));
            }
        }
        plot::write_png(
            &out.join("isokinetic_ratios.png"),
            &Plot {
                title: "isokinetic moment at 90° / isometric moment at 90° (sims 14–25)".into(),
                x_label: "angular speed [rad/s]".into(),
                y_label: "ratio to isometric".into(),
                series,
            },
        )?;
        let _ = writeln!(
            md,
            "## Isokinetic (simulations 14–25)\n\n![isokinetic](isokinetic_ratios.png)\n"
        );
        let _ = writeln!(
            md,
            "| sim | load case | moment at 90° (N m) | isometric at 90° (N m) | ratio | wall (s) |\n|---|---|---|---|---|---|"
        );
        for r in &kin {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} |",
                r.id,
                r.load_case,
                fmt(num(r, "moment_at_90_nm"), 2),
                fmt(num(r, "isometric_moment_at_90_nm"), 2),
                fmt(num(r, "ratio_to_isometric"), 3),
                fmt(num(r, "wall_time_s"), 2)
            );
        }
        let _ = writeln!(
            md,
            "\nThe paper reports these only as curves; the expected ordering is eccentric > isometric > concentric (docs/model.md §3 force–velocity law).\n"
        );
    }
    closed_loop_section(&mut md, out, results)?;
    deformable_against_rigid_section(&mut md, out, results)?;
    Ok(crate::io::write_atomic(
        out.join("report.md"),
        md.as_bytes(),
    )?)
}

/// Simulations 26–32: the paper's setup beside what was run, the figures of merit,
/// and one figure of all angle histories.
fn closed_loop_section(
    md: &mut String,
    out: &Path,
    results: &[RunResult],
) -> Result<(), ReportError> {
    let runs: Vec<&RunResult> = results
        .iter()
        .filter(|r| matches!(r.kind, Kind::ClosedLoop { .. }))
        .collect();
    if runs.is_empty() {
        return Ok(());
    }
    let series = runs
        .iter()
        .map(|r| {
            Series::new(
                format!("sim {}", r.id),
                r.trace
                    .time
                    .iter()
                    .cloned()
                    .zip(r.trace.angle.iter().map(|a| a.to_degrees()))
                    .collect(),
            )
        })
        .collect();
    plot::write_png(
        &out.join("closed_loop_angles.png"),
        &Plot {
            title: "closed loop: elbow angle (sims 26–33)".into(),
            x_label: "time [s]".into(),
            y_label: "elbow flexion angle [deg]".into(),
            series,
        },
    )?;
    let _ = writeln!(
        md,
        "## Closed loop (simulations 26–34)\n\nThe FE arm as FMI master of the controller (docs/closed-loop.md). \
         Paper = Table 3's setup; run = what this project ran. **The elbow damper is not in the paper's model**: \
         it stands in for a damping source the rigid lower arm lacks and is sized for stability \
         (docs/closed-loop.md §3); runs without feedback have none.\n\n![closed loop](closed_loop_angles.png)\n"
    );
    let _ = writeln!(
        md,
        "| sim | load case | paper: lower arm, elbow, added mass | run: lower arm, elbow, elbow damper (not in the paper) | gains kp, ki, kd | controller | min / peak angle (°) at (s) | final (°) | peak a_f, a_e | H (ms) | wall (s) |\n|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for r in runs {
        // The gains actually run (a --gains override) are in the summary.
        let Kind::ClosedLoop {
            paper_lower_arm,
            paper_elbow,
            added_mass_kg,
            ..
        } = r.kind
        else {
            continue;
        };
        let paper = (paper_lower_arm, paper_elbow, added_mass_kg);
        let (extreme, at) = match (num(r, "min_angle_deg"), num(r, "peak_angle_deg")) {
            (Some(m), _) => (format!("min {m:.2}"), num(r, "time_of_min_s")),
            (None, Some(p)) => (format!("peak {p:.2}"), num(r, "time_of_peak_s")),
            _ => ("—".into(), None),
        };
        let text = |k: &str| {
            r.summary
                .get(k)
                .and_then(Value::as_str)
                .unwrap_or("—")
                .to_string()
        };
        let gain = |k: &str| {
            fmt(
                r.summary
                    .get("gains")
                    .and_then(|g| g.get(k))
                    .and_then(Value::as_f64),
                1,
            )
        };
        let _ = writeln!(
            md,
            "| {} | {} | {:?}, {:?}, {} kg | {}, {}, {} | {}, {}, {} | {} | {} at {} | {} | {}, {} | {} | {} |",
            r.id,
            r.load_case,
            paper.0,
            paper.1,
            paper.2,
            text("lower_arm"),
            text("elbow_joint"),
            match num(r, "elbow_damping_nms_per_rad") {
                Some(d) if d > 0.0 => format!("{d} N m s/rad"),
                _ => "none".into(),
            },
            gain("kp"),
            gain("ki"),
            gain("kd"),
            text("controller"),
            extreme,
            fmt(at, 3),
            fmt(num(r, "final_angle_deg"), 2),
            fmt(num(r, "peak_flexor_activation"), 3),
            fmt(num(r, "peak_extensor_activation"), 3),
            fmt(num(r, "macro_step_s").map(|h| h * 1e3), 2),
            fmt(num(r, "wall_time_s"), 2)
        );
    }
    md.push('\n');
    Ok(())
}

/// The pulse test's pairs that differ in one part of the arm, when the matrix ran
/// both: 33 (the deformable lower arm) against 32 (the rigid one), 34 (the contact
/// elbow) against 33 (the hinge), the same rig and gains.
fn deformable_against_rigid_section(
    md: &mut String,
    out: &Path,
    results: &[RunResult],
) -> Result<(), ReportError> {
    pair_section(
        md,
        out,
        results,
        (32, 33),
        "the deformable lower arm in the pulse test",
        "33's lower arm is the FE forearm (docs/deformable-arm.md)",
    )?;
    pair_section(
        md,
        out,
        results,
        (33, 34),
        "the contact elbow in the pulse test",
        "34's elbow is bones in contact held by ligaments (docs/contact-elbow.md)",
    )
}

/// Simulation `b` against `a` (ids): `compare`'s figures, the FE time of each and
/// their ratio, and the overlay `sim<b>_vs_sim<a>.png`.
fn pair_section(
    md: &mut String,
    out: &Path,
    results: &[RunResult],
    (a_id, b_id): (u32, u32),
    topic: &str,
    what: &str,
) -> Result<(), ReportError> {
    let find = |id: u32| {
        results
            .iter()
            .find(|r| r.id == id && r.trace.time.len() > 1)
    };
    let (Some(ra), Some(rb)) = (find(a_id), find(b_id)) else {
        return Ok(());
    };
    let text = |r: &RunResult, key: &str| {
        r.summary
            .get(key)
            .and_then(Value::as_str)
            .unwrap_or("?")
            .to_string()
    };
    let trace = |r: &RunResult| compare::AngleTrace {
        label: match r.summary.get("elbow_joint").and_then(Value::as_str) {
            Some(elbow) if elbow != "revolute" => {
                format!("{} ({}, {elbow})", r.id, text(r, "lower_arm"))
            }
            _ => format!("{} ({})", r.id, text(r, "lower_arm")),
        },
        time: r.trace.time.clone(),
        angle_deg: r.trace.angle.iter().map(|a| a.to_degrees()).collect(),
        stopped_by: r.stopped.clone(),
    };
    let (a, b) = (trace(ra), trace(rb));
    let c = compare::compare(&a, &b).map_err(|message| ReportError::Data {
        path: out.join("report.md").display().to_string(),
        message,
    })?;
    let image = format!("sim{b_id}_vs_sim{a_id}.png");
    compare::write_overlay(
        &out.join(&image),
        &format!("simulation {b_id} against {a_id}"),
        &a,
        &b,
    )?;
    let fe = |r: &RunResult| num(r, "fe_time_s");
    let ratio = match (fe(rb), fe(ra)) {
        (Some(x), Some(y)) if y > 0.0 => format!("{:.1}", x / y),
        _ => "—".into(),
    };
    let _ = writeln!(
        md,
        "### {b_id} against {a_id}: {topic}\n\n\
         Same rig, gains and damper; {what}. \
         Lag: the shift of {b_id} against {a_id} that best correlates the two angle traces from {a_id}'s peak on \
         (docs/armsim.md, `armsim compare`). FE times are of this matrix's runs, which shared the cores.\n\n\
         ![{b_id} against {a_id}]({image})\n\n\
         | | {} | {} |\n|---|---|---|\n\
         | peak (°) at (s) | {:.3} at {:.3} | {:.3} at {:.3} |\n\
         | final (°) | {:.3} | {:.3} |\n\
         | FE time (s) | {} | {} |\n\n\
         Lag of {b_id} behind {a_id}: **{:+.0} ms**; RMS difference {:.3}°; FE time ratio {b_id} / {a_id}: {ratio}.\n",
        a.label,
        b.label,
        c.a.peak_deg,
        c.a.time_of_peak_s,
        c.b.peak_deg,
        c.b.time_of_peak_s,
        c.a.final_deg,
        c.b.final_deg,
        fmt(fe(ra), 2),
        fmt(fe(rb), 2),
        1e3 * c.lag_s,
        c.rms_deg,
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{lookup, Trace};
    use serde_json::json;

    /// A closed-loop result of Table 3 row `id` whose angle is `angle(t)` [deg] every
    /// 1 ms for 2 s, with the summary keys the report reads.
    fn result(id: u32, lower_arm: &str, fe_time_s: f64, angle: impl Fn(f64) -> f64) -> RunResult {
        let time: Vec<f64> = (0..=2000).map(|k| k as f64 * 1e-3).collect();
        let angle: Vec<f64> = time.iter().map(|&t| angle(t).to_radians()).collect();
        let summary = json!({"id": id, "lower_arm": lower_arm, "fe_time_s": fe_time_s});
        RunResult {
            id,
            load_case: "pulse".into(),
            kind: lookup(id).unwrap().kind,
            muscle_names: Vec::new(),
            trace: Trace {
                time,
                angle,
                ..Trace::default()
            },
            summary: summary.as_object().unwrap().clone(),
            stopped: None,
        }
    }

    #[test]
    fn the_report_sets_33_beside_32_with_their_lag_and_fe_time_ratio() {
        // 33's trace is 32's 25 ms later: the report must give that lag (the
        // definition's exact answer for a delayed copy), the peaks of the closed
        // form, the FE time ratio 50 / 2 = 25, and the overlay beside the report.
        let swing = |t: f64| {
            if t < 0.1 {
                88.0
            } else {
                88.0 + 1.8
                    * (-(t - 0.1) / 0.5).exp()
                    * (std::f64::consts::TAU * 3.2 * (t - 0.1)).sin()
            }
        };
        let results = [
            result(32, "rigid", 2.0, swing),
            result(33, "deformable", 50.0, |t| swing(t - 0.025)),
        ];
        let dir = tempfile::tempdir().unwrap();
        write_report(dir.path(), &results, &[], 1.0, 1).unwrap();
        let md = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
        let section = &md[md
            .find("### 33 against 32")
            .expect("no 33 against 32 section")..];
        assert!(
            section.contains("| | 32 (rigid) | 33 (deformable) |"),
            "{section}"
        );
        assert!(section.contains("**+25 ms**"), "{section}");
        assert!(section.contains("FE time ratio 33 / 32: 25.0"), "{section}");
        assert!(dir.path().join("sim33_vs_sim32.png").is_file());
        // 34 (the contact elbow) 10 ms behind 33: its own section, its elbow named.
        let mut r34 = result(34, "deformable", 60.0, |t| swing(t - 0.035));
        r34.summary.insert("elbow_joint".into(), json!("contact"));
        let with_34 = [results[0].clone(), results[1].clone(), r34];
        let dir = tempfile::tempdir().unwrap();
        write_report(dir.path(), &with_34, &[], 1.0, 1).unwrap();
        let md = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
        let section = &md[md
            .find("### 34 against 33")
            .expect("no 34 against 33 section")..];
        assert!(
            section.contains("| | 33 (deformable) | 34 (deformable, contact) |"),
            "{section}"
        );
        assert!(section.contains("**+10 ms**"), "{section}");
        assert!(dir.path().join("sim34_vs_sim33.png").is_file());
        // Without 33 there is no such section.
        let dir = tempfile::tempdir().unwrap();
        write_report(dir.path(), &results[..1], &[], 1.0, 1).unwrap();
        let md = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
        assert!(!md.contains("33 against 32"));
    }
}
