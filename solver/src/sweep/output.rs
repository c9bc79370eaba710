//! `sweep.csv` (one row per point, keyed by `point`), `sweep.png` and
//! `stability_map.png`, written atomically (`crate::io`).
//!
//! The rows are in point order and hold only what the point's run determines (no
//! wall times), so the same study gives the same bytes however its points were
//! spread over threads or machines: `scripts/sweep_ray.py` gathers the rows of
//! single-point runs into the file a local sweep writes.

use std::io::Write;
use std::path::Path;

use super::run::{extreme_keys, PointResult};
use super::stability::Class;
use super::study::{Design, Study};
use crate::io::atomic::AtomicFile;
use crate::io::csv::{CsvWriter, Field};
use crate::report::plot::{self, Plot, Series};

/// The header of `sweep.csv`: `point`, the parameters, the figures, the stability
/// class and its figures, `complete`, `error`.
pub fn header(study: &Study) -> Vec<String> {
    let (peak, time) = extreme_keys(study.scenario.load);
    let mut h = vec!["point".to_string()];
    h.extend(study.parameters.iter().map(|p| p.name.to_string()));
    h.extend(
        [
            peak,
            time,
            "final_angle_deg",
            "rms_error_deg",
            "stability",
            "amplitude_deg",
            "amplitude_ratio",
            "period_s",
            "diverged_at_s",
            "complete",
            "error",
        ]
        .map(String::from),
    );
    h
}

/// The CSV text of `rows` under the study's header.
pub fn write_csv<W: Write>(out: W, study: &Study, rows: &[PointResult]) -> std::io::Result<()> {
    let mut csv = CsvWriter::new(out, &header(study))?;
    for r in rows {
        let mut fields = vec![Field::Integer(r.point as i64)];
        fields.extend(r.values.iter().map(|&v| Field::Real(v)));
        match &r.figures {
            Some(f) => fields.extend(
                [
                    f.extreme_angle_deg,
                    f.time_of_extreme_s,
                    f.final_angle_deg,
                    f.rms_error_deg,
                ]
                .map(Field::Real),
            ),
            // A run that could not be made has no figures: empty fields.
            None => fields.extend([Field::Text(""); 4]),
        }
        match &r.stability {
            Some(st) => {
                let opt = |v: Option<f64>| v.map_or(Field::Text(""), Field::Real);
                fields.extend([
                    Field::Text(st.class.name()),
                    Field::Real(st.amplitude_deg),
                    Field::Real(st.amplitude_ratio),
                    opt(st.period_s),
                    opt(st.diverged_at_s),
                ]);
            }
            None => fields.extend([Field::Text(""); 5]),
        }
        fields.push(Field::Text(if r.complete { "true" } else { "false" }));
        fields.push(Field::Text(r.error.as_deref().unwrap_or("")));
        csv.write_fields(fields)?;
    }
    csv.finish().map(drop)
}

/// Writes `dir/sweep.csv` atomically.
pub fn save_csv(dir: &Path, study: &Study, rows: &[PointResult]) -> Result<(), String> {
    let path = dir.join("sweep.csv");
    let mut file = AtomicFile::create(&path).map_err(|e| e.to_string())?;
    write_csv(&mut file, study, rows).map_err(|e| format!("{}: {e}", path.display()))?;
    file.commit().map_err(|e| e.to_string())
}

/// One line of the plot: its (x, y) points.
type Line = Vec<(f64, f64)>;

/// The plot: the extreme angle and the RMS error against the first parameter,
/// one line per combination of the other parameters' values (a grid), or dots
/// (a Latin hypercube). Only complete runs are drawn. None when there is none.
pub fn plot(study: &Study, rows: &[PointResult]) -> Option<Vec<Plot>> {
    let (peak_key, _) = extreme_keys(study.scenario.load);
    let x_name = study.parameters[0].name;
    let x_label = format!("{x_name} [{}]", study.parameters[0].unit);
    let done: Vec<&PointResult> = rows.iter().filter(|r| r.complete).collect();
    if done.is_empty() {
        return None;
    }
    let failed = rows.len() - done.len();
    let note = if failed > 0 {
        format!(" ({failed} failed points not drawn)")
    } else {
        String::new()
    };
    let panel = |title: &str, y_label: &str, y: &dyn Fn(&PointResult) -> f64| {
        let series = match &study.design {
            Design::LatinHypercube { .. } => {
                vec![
                    Series::new("points", done.iter().map(|r| (r.values[0], y(r))).collect())
                        .markers(),
                ]
            }
            Design::Grid(_) => {
                // Grid points come with the first parameter slowest; group by the
                // rest, in the order they first appear, and sort each line by x.
                let mut lines: Vec<(Vec<f64>, Line)> = Vec::new();
                for r in &done {
                    let rest = r.values[1..].to_vec();
                    let pt = (r.values[0], y(r));
                    match lines.iter_mut().find(|(k, _)| *k == rest) {
                        Some((_, pts)) => pts.push(pt),
                        None => lines.push((rest, vec![pt])),
                    }
                }
                lines
                    .into_iter()
                    .map(|(rest, mut pts)| {
                        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                        let name = study.parameters[1..]
                            .iter()
                            .zip(&rest)
                            .map(|(p, v)| format!("{} = {v}", p.name))
                            .collect::<Vec<_>>()
                            .join(", ");
                        let name = if name.is_empty() {
                            "points".into()
                        } else {
                            name
                        };
                        Series::new(name, pts)
                    })
                    .collect()
            }
        };
        Plot {
            title: format!("{}: {title}{note}", study.scenario_name),
            x_label: x_label.clone(),
            y_label: y_label.into(),
            series,
        }
    };
    let nan = f64::NAN;
    Some(vec![
        panel(
            &format!("{peak_key} against {x_name}"),
            "angle [deg]",
            &|r| r.figures.map_or(nan, |f| f.extreme_angle_deg),
        ),
        panel(
            &format!("rms_error_deg against {x_name}"),
            "RMS error from the reference [deg]",
            &|r| r.figures.map_or(nan, |f| f.rms_error_deg),
        ),
    ])
}

/// At most this many panels in the stability map (400 px each).
pub const MAX_MAP_PANELS: usize = 12;

/// The stability map: the second parameter against the first, one dot per point
/// coloured by its class, one panel per combination of the other parameters'
/// values (a grid; a hypercube's points all go in one panel). None with fewer than
/// two parameters, no classified point, or more than [`MAX_MAP_PANELS`] panels.
pub fn stability_map(study: &Study, rows: &[PointResult]) -> Option<Vec<Plot>> {
    if study.parameters.len() < 2 {
        return None;
    }
    let grid = matches!(study.design, Design::Grid(_));
    let mut panels: Vec<(Vec<f64>, Vec<&PointResult>)> = Vec::new();
    for r in rows.iter().filter(|r| r.stability.is_some()) {
        let key = if grid {
            r.values[2..].to_vec()
        } else {
            Vec::new()
        };
        match panels.iter_mut().find(|(k, _)| *k == key) {
            Some((_, v)) => v.push(r),
            None => panels.push((key, vec![r])),
        }
    }
    if panels.is_empty() || panels.len() > MAX_MAP_PANELS {
        return None;
    }
    let (px, py) = (&study.parameters[0], &study.parameters[1]);
    let classes = [Class::Stable, Class::LimitCycle, Class::Diverged];
    Some(
        panels
            .into_iter()
            .map(|(key, pts)| {
                let rest = study.parameters[2..]
                    .iter()
                    .zip(&key)
                    .map(|(p, v)| format!("{} = {v}", p.name))
                    .collect::<Vec<_>>()
                    .join(", ");
                let series = classes
                    .iter()
                    .map(|&c| {
                        let xy = pts
                            .iter()
                            .filter(|r| r.stability.map(|s| s.class) == Some(c))
                            .map(|r| (r.values[0], r.values[1]))
                            .collect();
                        Series::new(c.name(), xy).markers()
                    })
                    .collect();
                Plot {
                    title: if rest.is_empty() {
                        format!("{}: stability", study.scenario_name)
                    } else {
                        format!("{}: stability, {rest}", study.scenario_name)
                    },
                    x_label: format!("{} [{}]", px.name, px.unit),
                    y_label: format!("{} [{}]", py.name, py.unit),
                    series,
                }
            })
            .collect(),
    )
}

/// Writes `dir/sweep.png` and, with two parameters or more, `dir/stability_map.png`
/// (atomically). The names of the files written.
pub fn save_plot(
    dir: &Path,
    study: &Study,
    rows: &[PointResult],
) -> Result<Vec<&'static str>, String> {
    let mut written = Vec::new();
    for (name, panels) in [
        ("sweep.png", plot(study, rows)),
        ("stability_map.png", stability_map(study, rows)),
    ] {
        if let Some(panels) = panels {
            plot::write_png_panels(&dir.join(name), &panels).map_err(|e| e.to_string())?;
            written.push(name);
        }
    }
    Ok(written)
}
