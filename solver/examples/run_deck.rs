//! Runs a deck to its end time and writes its time histories as CSV.
//!
//! `cargo run -p solver --release --example run_deck -- deck.json [out.csv]`

use solver::fe::Simulation;

fn main() {
    let mut args = std::env::args().skip(1);
    let Some(deck) = args.next() else {
        eprintln!("usage: run_deck DECK.json [OUT.csv]");
        std::process::exit(2);
    };
    let out = args.next();
    let result = Simulation::from_deck(&deck).and_then(|mut sim| {
        let (dt, what) = sim.stable_dt()?;
        eprintln!("stable step at t = 0: {dt:.3e} s, set by {}", what.unwrap_or("nothing (dt_max)"));
        let start = std::time::Instant::now();
        let run = sim.run();
        let e = sim.energies();
        eprintln!(
            "t = {:.6} s, {} steps, last Δt = {:.3e} s, {:.3} s wall; energies at t = {:.6}: kinetic {:.6e}, internal {:.6e}, damping {:.6e}, hourglass {:.6e}, external {:.6e}, balance error {:.3e}",
            sim.time(), sim.steps(), sim.last_dt(), start.elapsed().as_secs_f64(), e.time, e.kinetic, e.internal, e.damping, e.hourglass, e.external, e.balance_error
        );
        if let Some(path) = &out {
            sim.history().save_csv(path)?;
        }
        run
    });
    if let Err(e) = result {
        eprintln!("{deck}: {e}");
        std::process::exit(1);
    }
}
