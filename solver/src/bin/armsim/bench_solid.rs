//! `armsim bench --solid --elements N`: the engine's cost per hexahedron and step
//! on a generated cantilever (`fe::cantilever`), on one thread and on all, with the
//! process's peak memory: one JSON line, for scaling studies
//! (`scripts/bench_solid_scaling.py`, docs/benchmarks.md).

use std::time::Instant;

use serde_json::json;
use solver::fe::cantilever::{cantilever, divisions_for};
use solver::fe::Simulation;

#[derive(clap::Args, Debug)]
pub(crate) struct SolidBenchArgs {
    /// Time the engine on a generated solid instead of a closed-loop simulation.
    #[arg(long, requires = "elements")]
    pub solid: bool,
    /// --solid: hexahedra in the block (exactly: a·b·c = N, as near a cube as N's
    /// factors allow).
    #[arg(long, value_name = "N", requires = "solid")]
    elements: Option<usize>,
    /// --solid: steps timed per thread count (default: about 2·10⁶ element cycles,
    /// at least 10).
    #[arg(long, value_name = "STEPS", requires = "solid")]
    steps: Option<usize>,
}

/// Hexahedra beyond this would not fit a benchmark machine's memory (about 2 kB
/// each with their nodes): refused before anything is allocated.
const MAX_ELEMENTS: usize = 10_000_000;

pub(crate) fn cmd_bench_solid(args: &SolidBenchArgs) -> Result<(), String> {
    let n = args.elements.unwrap_or(0);
    if n == 0 || n > MAX_ELEMENTS {
        return Err(format!(
            "--elements {n}: must be between 1 and {MAX_ELEMENTS}"
        ));
    }
    let steps = args.steps.unwrap_or((2_000_000 / n).max(10));
    if steps == 0 {
        return Err("--steps 0: must be at least 1".into());
    }
    let divisions = divisions_for(n);
    let model = cantilever(divisions);
    let threads = rayon::current_num_threads();
    let one = timed_run(&model, steps, 1)?;
    let all = timed_run(&model, steps, threads)?;
    let per_cycle = |wall: f64| wall / (steps * n) as f64 * 1e9;
    // The same steps on any number of threads must give the same bits
    // (docs/fe-engine.md: elements evaluated in parallel, summed in order).
    let identical = one.positions == all.positions;
    let line = json!({
        "elements": n,
        "divisions": divisions,
        "nodes": model.nodes.len(),
        "threads": threads,
        "steps": steps,
        "dt_s": all.dt,
        "ns_per_element_cycle_1_thread": round(per_cycle(one.wall), 1),
        "ns_per_element_cycle_all_threads": round(per_cycle(all.wall), 1),
        "speedup": round(one.wall / all.wall, 3),
        "wall_s_per_simulated_s_all_threads": round(all.wall / (steps as f64 * all.dt), 1),
        "identical_bits": identical,
        "peak_rss_mb": peak_rss_mb().map(|m| round(m, 1)),
    });
    println!("{line}");
    if !identical {
        return Err("1 thread and all threads gave different positions".into());
    }
    Ok(())
}

struct Timed {
    wall: f64,
    dt: f64,
    positions: Vec<[u64; 3]>,
}

/// `steps` engine steps on a pool of `threads`, after two untimed ones (the first
/// step sets up what later steps reuse).
fn timed_run(
    model: &solver::fe::model::Model,
    steps: usize,
    threads: usize,
) -> Result<Timed, String> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| e.to_string())?;
    pool.install(|| {
        let mut sim = Simulation::new(model).map_err(|e| e.to_string())?;
        for _ in 0..2 {
            sim.step().map_err(|e| e.to_string())?;
        }
        let start = Instant::now();
        for _ in 0..steps {
            sim.step().map_err(|e| e.to_string())?;
        }
        let wall = start.elapsed().as_secs_f64();
        let positions = (0..model.nodes.len())
            .map(|k| {
                let x = sim.node_position(k).expect("a node of the model");
                [x.x.to_bits(), x.y.to_bits(), x.z.to_bits()]
            })
            .collect();
        Ok(Timed {
            wall,
            dt: sim.last_dt(),
            positions,
        })
    })
}

fn round(x: f64, digits: i32) -> f64 {
    let s = 10f64.powi(digits);
    (x * s).round() / s
}

/// The process's peak resident memory (VmHWM) [MB], where /proc tells it.
fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}
