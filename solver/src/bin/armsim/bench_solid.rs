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
    /// --solid: steps timed per thread count and round (default: about 2·10⁶
    /// element cycles, at least 10).
    #[arg(long, value_name = "STEPS", requires = "solid")]
    steps: Option<usize>,
    /// --solid: rounds, each timing STEPS on one thread and then STEPS on all; the
    /// best round of each is reported (a shared machine's slow spells fall on both
    /// alike).
    #[arg(long, value_name = "R", default_value_t = 3, requires = "solid")]
    rounds: usize,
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
    if args.rounds == 0 {
        return Err("--rounds 0: must be at least 1".into());
    }
    let divisions = divisions_for(n);
    let model = cantilever(divisions);
    let threads = rayon::current_num_threads();
    let mut one = Runner::new(&model, 1)?;
    // The memory of one copy of the model, stepped: read before the second exists.
    let peak_rss = peak_rss_mb();
    let mut all = Runner::new(&model, threads)?;
    let (mut best_one, mut best_all) = (f64::INFINITY, f64::INFINITY);
    let mut speedups = Vec::with_capacity(args.rounds);
    for _ in 0..args.rounds {
        let (w1, wn) = (one.time(steps)?, all.time(steps)?);
        best_one = best_one.min(w1);
        best_all = best_all.min(wn);
        speedups.push(round(w1 / wn, 3));
    }
    let per_cycle = |wall: f64| wall / (steps * n) as f64 * 1e9;
    // The same steps on any number of threads must give the same bits
    // (docs/fe-engine.md: elements evaluated in parallel, summed in order).
    let identical = one.positions() == all.positions();
    let dt = all.sim.last_dt();
    let line = json!({
        "elements": n,
        "divisions": divisions,
        "nodes": model.nodes.len(),
        "threads": threads,
        "steps": steps,
        "rounds": args.rounds,
        "dt_s": dt,
        "ns_per_element_cycle_1_thread": round(per_cycle(best_one), 1),
        "ns_per_element_cycle_all_threads": round(per_cycle(best_all), 1),
        "speedup": round(best_one / best_all, 3),
        "speedup_per_round": speedups,
        "wall_s_per_simulated_s_all_threads": round(best_all / (steps as f64 * dt), 1),
        "identical_bits": identical,
        "peak_rss_mb": peak_rss.map(|m| round(m, 1)),
    });
    println!("{line}");
    if !identical {
        return Err("1 thread and all threads gave different positions".into());
    }
    Ok(())
}

/// One simulation of the block on its own pool of threads.
struct Runner {
    pool: rayon::ThreadPool,
    sim: Simulation,
}

impl Runner {
    /// The model on a pool of `threads`, after two untimed steps (the first step
    /// sets up what later steps reuse).
    fn new(model: &solver::fe::model::Model, threads: usize) -> Result<Runner, String> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| e.to_string())?;
        let mut sim = Simulation::new(model).map_err(|e| e.to_string())?;
        pool.install(|| (0..2).try_for_each(|_| sim.step().map_err(|e| e.to_string())))?;
        Ok(Runner { pool, sim })
    }

    /// The wall time [s] of the next `steps` steps.
    fn time(&mut self, steps: usize) -> Result<f64, String> {
        let sim = &mut self.sim;
        self.pool.install(|| {
            let start = Instant::now();
            for _ in 0..steps {
                sim.step().map_err(|e| e.to_string())?;
            }
            Ok(start.elapsed().as_secs_f64())
        })
    }

    /// Every node's position, bit for bit.
    fn positions(&self) -> Vec<[u64; 3]> {
        (0..)
            .map_while(|k| self.sim.node_position(k))
            .map(|x| [x.x.to_bits(), x.y.to_bits(), x.z.to_bits()])
            .collect()
    }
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
