//! The muscle law of docs/model.md §3 written out independently of the crate, for the
//! tests that compare the FE arm's moments with it.

use solver::arm::ArmModel;

/// The law of docs/model.md §3, written out independently of the crate: the force of
/// muscle i at activation a, length l, lengthening velocity V, without (`damping`
/// false) or with the parallel damping, clamped at ≥ 0.
pub fn law_force(arm: &ArmModel, i: usize, a: f64, l: f64, vel: f64, damping: bool) -> f64 {
    let mu = &arm.muscles()[i];
    let m = arm.material(mu.group);
    let x = l / mu.l_opt_m;
    let fl = (-((x - 1.0) / mu.c_sh).powi(2)).exp();
    let v = vel / (m.v_max_lopt_per_s * mu.l_opt_m);
    let fv = if v <= -1.0 {
        0.0
    } else if v <= 0.0 {
        (1.0 + v) / (1.0 - v / m.c_short)
    } else {
        (1.0 + v * m.c_mvl / m.c_leng) / (1.0 + v / m.c_leng)
    };
    let pe = if x > 1.0 {
        m.sigma_max / (m.c_pe.exp() - 1.0) * ((m.c_pe / m.pe_max * (x - 1.0)).exp() - 1.0)
    } else {
        0.0
    };
    let d = if damping {
        m.damping / mu.l_opt_m * vel
    } else {
        0.0
    };
    ((a * fl * fv * m.sigma_max + pe + d) * mu.pcsa_m2).max(0.0)
}
