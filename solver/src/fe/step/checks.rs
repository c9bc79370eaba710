//! Phase 6 of the step: stop a run that has gone wrong, naming what did
//! (docs/fe-engine.md §7): a non-finite node or body state, an energy drift beyond
//! the threshold, or a velocity-jump energy beyond the energy scale (a blow-up).

use nalgebra::Vector3;
use rayon::prelude::*;

use crate::fe::assembly::Nodes;
use crate::fe::energy::Energies;
use crate::fe::error::SimError;
use crate::fe::rigid::Body;
use crate::fe::step::update::{NODE_CHUNK, PARALLEL_MIN_NODES};

type V3 = Vector3<f64>;

/// Steps during which the energy drift is reported but does not stop the run.
///
/// A load that starts from zero energy (a ramp, gravity switched on) makes the
/// relative residual of the first n steps O(1/n) — the trapezoidal work and the
/// central-difference kinetic energy differ by one step's worth while the energy
/// scale is still that of a few steps — without anything being wrong (a cantilever
/// under a smooth tip-load ramp shows 6 % after 3 steps, 0.003 % once loaded).
/// Blow-ups are still caught from the first step: the velocity-jump test below
/// does not wait, and an unstable step makes the jump energy grow exponentially.
pub const ENERGY_DRIFT_GRACE_STEPS: u64 = 100;

/// Every node's position and velocity and every body's state must be finite. The
/// error names the first quantity that is not, and its value
/// (`node 3 velocity = [NaN, 0, 0]`, `rigid body 1 (forearm) angular momentum = ...`).
pub(crate) fn check_finite(time: f64, nodes: &Nodes, bodies: &[Body]) -> Result<(), SimError> {
    let bad = |v: &[f64]| !v.iter().all(|c| c.is_finite());
    let show = |v: &[f64]| {
        let parts: Vec<String> = v.iter().map(|c| format!("{c:e}")).collect();
        format!("[{}]", parts.join(", "))
    };
    // The common case, every value finite, is checked first on every core for a
    // big mesh (a serial section of every step otherwise); the search for the
    // first bad node, below, only runs when there is one.
    let finite = |p: &V3| p.iter().all(|c| c.is_finite());
    let all_finite = if nodes.x.len() >= PARALLEL_MIN_NODES {
        (nodes.x.par_chunks(NODE_CHUNK))
            .zip(nodes.v.par_chunks(NODE_CHUNK))
            .all(|(x, v)| x.iter().chain(v).all(finite))
    } else {
        nodes.x.iter().chain(&nodes.v).all(finite)
    };
    if !all_finite {
        for k in 0..nodes.x.len() {
            for (name, v) in [("position", &nodes.x[k]), ("velocity", &nodes.v[k])] {
                if bad(v.as_slice()) {
                    return Err(SimError::NonFinite {
                        time,
                        what: format!("node {k} {name} = {}", show(v.as_slice())),
                    });
                }
            }
        }
    }
    for (b, body) in bodies.iter().enumerate() {
        let name = if body.name.is_empty() {
            String::new()
        } else {
            format!(" ({})", body.name)
        };
        let orientation = body.orientation.coords;
        for (quantity, v) in [
            ("centre", body.center.as_slice()),
            ("velocity", body.velocity.as_slice()),
            ("angular momentum", body.angular_momentum.as_slice()),
            ("orientation", orientation.as_slice()),
        ] {
            if bad(v) {
                return Err(SimError::NonFinite {
                    time,
                    what: format!("rigid body {b}{name} {quantity} = {}", show(v)),
                });
            }
        }
    }
    Ok(())
}

/// The energy balance after `steps` steps, against `threshold` (None: not checked).
pub(crate) fn check_energy(
    steps: u64,
    e: &Energies,
    threshold: Option<f64>,
) -> Result<(), SimError> {
    if let Some(threshold) = threshold {
        // Drift beyond the threshold, or a velocity-jump energy beyond the whole
        // energy scale (stable steps keep it below (2·safety)²/4 < 1): see energy.rs.
        let judged = steps > ENERGY_DRIFT_GRACE_STEPS;
        if !(e.drift.is_finite() && e.step_jump.is_finite()) || (judged && e.drift > threshold) {
            return Err(SimError::EnergyBalance {
                time: e.time,
                error: e.drift,
                threshold,
            });
        }
        // The jump test: in a stable run J stays below the energy scale; an
        // amplifying mode keeps J above it from step to step (1.12× at 3× the stable
        // step). Not in the first two steps: from rest, the start-up half-step
        // makes J equal the scale there (1 + 2e-10 in the solid patch test).
        let jump_judged = steps > 2;
        let jump_limit = 1.0;
        if jump_judged && e.step_jump > jump_limit {
            return Err(SimError::EnergyBalance {
                time: e.time,
                error: e.step_jump,
                threshold: jump_limit,
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::test_models::{free_body, free_nodes};
    use nalgebra::Vector3;

    type V3 = Vector3<f64>;

    #[test]
    fn a_nan_position_is_caught_naming_the_node() {
        let mut nodes = free_nodes(&[(V3::zeros(), 1.0); 4]);
        assert!(check_finite(0.5, &nodes, &[]).is_ok());
        nodes.x[3].y = f64::NAN;
        let err = check_finite(0.5, &nodes, &[]).unwrap_err();
        match err {
            SimError::NonFinite { time, what } => {
                assert_eq!(time, 0.5);
                // NaN's `{:e}` is "NaN"; 0 is "0e0".
                assert_eq!(what, "node 3 position = [0e0, NaN, 0e0]");
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn in_a_big_mesh_the_first_bad_node_is_named_on_any_number_of_threads() {
        // Past `PARALLEL_MIN_NODES` the check runs in parallel chunks: two bad
        // nodes in different chunks, the lower-numbered one (a velocity) is named,
        // on one thread and on three.
        let n = PARALLEL_MIN_NODES + 3 * NODE_CHUNK;
        let mut nodes = free_nodes(&vec![(V3::zeros(), 1.0); n]);
        let check = |nodes: &Nodes, threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| check_finite(1.0, nodes, &[]))
        };
        assert!(check(&nodes, 3).is_ok());
        let (first, second) = (NODE_CHUNK + 7, n - 1);
        nodes.x[second].z = f64::INFINITY;
        nodes.v[first].x = f64::NAN;
        for threads in [1, 3] {
            match check(&nodes, threads).unwrap_err() {
                SimError::NonFinite { what, .. } => {
                    assert_eq!(what, format!("node {first} velocity = [NaN, 0e0, 0e0]"))
                }
                other => panic!("{other:?}"),
            }
        }
    }

    #[test]
    fn an_infinite_body_velocity_is_caught_naming_the_body() {
        let nodes = free_nodes(&[]);
        let mut bodies = [
            free_body(V3::zeros(), 1.0, 1.0),
            free_body(V3::zeros(), 1.0, 1.0),
        ];
        bodies[1].velocity.x = f64::INFINITY;
        let err = check_finite(0.0, &nodes, &bodies).unwrap_err();
        assert!(
            matches!(&err, SimError::NonFinite { what, .. }
                if what.starts_with("rigid body 1") && what.ends_with(" velocity = [inf, 0e0, 0e0]")),
            "{err:?}"
        );
    }

    #[test]
    fn drift_is_judged_after_the_grace_steps_and_the_jump_after_two() {
        let drifting = Energies {
            drift: 0.06,
            ..Energies::default()
        };
        // 0.06 > 0.05 is tolerated while the energy scale builds up, not after.
        assert!(check_energy(ENERGY_DRIFT_GRACE_STEPS, &drifting, Some(0.05)).is_ok());
        assert!(matches!(
            check_energy(ENERGY_DRIFT_GRACE_STEPS + 1, &drifting, Some(0.05)),
            Err(SimError::EnergyBalance { error, threshold, .. }) if error == 0.06 && threshold == 0.05
        ));
        assert!(check_energy(ENERGY_DRIFT_GRACE_STEPS + 1, &drifting, None).is_ok());
        // A jump beyond the energy scale (1) stops the run from step 3 on.
        let jumping = Energies {
            step_jump: 1.5,
            ..Energies::default()
        };
        assert!(check_energy(2, &jumping, Some(0.05)).is_ok());
        assert!(matches!(
            check_energy(3, &jumping, Some(0.05)),
            Err(SimError::EnergyBalance { threshold, .. }) if threshold == 1.0
        ));
        // A non-finite energy stops it at once.
        let broken = Energies {
            drift: f64::NAN,
            ..Energies::default()
        };
        assert!(check_energy(1, &broken, Some(0.05)).is_err());
    }
}
