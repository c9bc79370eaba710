//! What a long FE run shows and writes while it runs, for the open-loop driver and
//! the closed loop alike: a bar of the simulated time on stderr, and the deformable
//! lower arm's mesh series (`report::mesh`).

use std::path::PathBuf;

use indicatif::{ProgressBar, ProgressStyle};

use super::ScenarioError;
use crate::arm::fe_model::FeArm;
use crate::report::mesh::PeriodicMeshWriter;

/// A bar of the simulated milliseconds up to `stop` [s] if `show` (indicatif draws
/// it only when stderr is a terminal), else a hidden one.
pub(crate) fn simulated_time_bar(stop: f64, show: bool) -> ProgressBar {
    if !show {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new((stop * 1e3).round() as u64);
    if let Ok(style) = ProgressStyle::with_template(
        "{elapsed_precise} [{bar:30}] {pos}/{len} ms simulated, {eta} left",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar
}

/// Moves the bar to the simulation's time (nothing for a hidden bar: a closed
/// loop calls this every millisecond, and indicatif's update costs about as
/// much as a step of the rigid arm in reduced coordinates).
pub(crate) fn show_time(bar: &ProgressBar, time: f64) {
    if !bar.is_hidden() {
        bar.set_position((time * 1e3).round() as u64);
    }
}

/// The mesh series `mesh` asks for (folder, interval [s]) of the deformable lower
/// arm: its flesh (the sleeve's included) as hexahedra, its muscles and bone beams
/// as lines. None without a request or for the rigid lower arm (it has no mesh).
pub(crate) fn mesh_writer(
    fe: &FeArm,
    mesh: Option<&(PathBuf, f64)>,
) -> Result<Option<PeriodicMeshWriter>, ScenarioError> {
    let (Some((dir, every)), Some(d)) = (mesh, &fe.deformable) else {
        return Ok(None);
    };
    // The mesh files are the first the run writes into its folder (the one above
    // `mesh/`): from here on that folder no longer holds the previous run whole,
    // so its seal goes now, not when the three files are written at the end.
    if let Some(run_dir) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
        crate::report::begin_run_dir(run_dir)
            .map_err(|e| ScenarioError::Options(format!("mesh files: {e}")))?;
    }
    PeriodicMeshWriter::new(
        dir,
        *every,
        d.tissue_nodes.clone().collect(),
        d.tissue_elements.clone(),
        fe.drawn_lines(),
    )
    .map(Some)
    .map_err(|e| ScenarioError::Options(format!("mesh files: {e}")))
}
