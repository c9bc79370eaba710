//! Drives `controller::Controller` directly (no FMI layer) over an input table, so that
//! tests can compare the FMU against the crate it wraps (tests/python/test_equivalence.py).
//!
//! Usage: `reference_run INPUT.csv OUTPUT.csv [kp ki kd]`
//!
//! INPUT.csv: header `time,elbow_angle,elbow_angle_reference`, then one row per
//! communication point t_0 < t_1 < ... ; the inputs of row k are those set before the
//! step from t_k to t_{k+1} (the last row's inputs are unused). Parameters are
//! `Params::default()`, with the gains replaced if given.
//! OUTPUT.csv: `time` and the six outputs at every t_k (t_0: the initial outputs),
//! printed with Rust's shortest round-trip float format, so parsing gives the exact bits.

use std::error::Error;
use std::fmt::Write as _;

use controller::{Controller, Inputs, Outputs, Params};

fn parse_row(line: &str, n: usize) -> Result<[f64; 3], Box<dyn Error>> {
    let fields: Vec<&str> = line.split(',').map(str::trim).collect();
    if fields.len() != 3 {
        return Err(format!("line {n}: expected 3 fields, got {}", fields.len()).into());
    }
    let mut row = [0.0; 3];
    for (slot, f) in row.iter_mut().zip(&fields) {
        *slot = f.parse().map_err(|e| format!("line {n}: {f:?}: {e}"))?;
    }
    Ok(row)
}

fn write_row(out: &mut String, t: f64, o: &Outputs) {
    let _ = writeln!(
        out,
        "{t},{},{},{},{},{},{}",
        o.flexor_activation,
        o.extensor_activation,
        o.moment_demand,
        o.flexor_excitation,
        o.extensor_excitation,
        o.delayed_elbow_angle
    );
}

fn main() -> Result<(), Box<dyn Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 3 && args.len() != 6 {
        return Err("usage: reference_run INPUT.csv OUTPUT.csv [kp ki kd]".into());
    }
    let mut params = Params::default();
    if args.len() == 6 {
        let g: Vec<f64> = args[3..6]
            .iter()
            .map(|a| a.parse())
            .collect::<Result<_, _>>()?;
        params.set_gains(g[0], g[1], g[2])?;
    }
    let text = std::fs::read_to_string(&args[1])?;
    let rows: Vec<[f64; 3]> = text
        .lines()
        .enumerate()
        .skip(1)
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| parse_row(l, i + 1))
        .collect::<Result<_, _>>()?;
    let first = rows.first().ok_or("input table has no rows")?;
    let inputs = |r: &[f64; 3]| Inputs {
        elbow_angle: r[1],
        elbow_angle_reference: r[2],
    };
    let mut c = Controller::new(params, first[0], inputs(first))?;
    let mut out = String::from(
        "time,flexor_activation,extensor_activation,moment_demand,flexor_excitation,extensor_excitation,delayed_elbow_angle\n",
    );
    write_row(&mut out, first[0], &c.outputs());
    for pair in rows.windows(2) {
        let (now, next) = (&pair[0], &pair[1]);
        // The same step size arithmetic a master uses: h = t_{k+1} - t_k.
        c.do_step(inputs(now), next[0] - now[0])?;
        write_row(&mut out, next[0], &c.outputs());
    }
    std::fs::write(&args[2], out)?;
    Ok(())
}
