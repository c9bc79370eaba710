//! Energy accounting: kinetic, internal (element work), damping, hourglass and
//! external work, and the energy-balance error.
//!
//! Works are accumulated from the nodal forces of each category and the position
//! increments, by the trapezoidal rule over each step:
//! W(t_n) = Σ_k ½ (f_k + f_{k+1})·Δx_{k+½}. At step n the integrator hands
//! [`Energy::add_work`] f_n·Δx_{n−½} and f_n·Δx_{n+½} (both known once the new
//! velocity is), which closes the trapezoid of the last step and opens the next.
//! The kinetic energy at t_n uses the whole-step velocity
//! v_n = (Δt₊ v_{n−½} + Δt₋ v_{n+½})/(Δt₋ + Δt₊).
//!
//! **What the residual contains.** Write J = ½ m αβ |v_{n+½} − v_{n−½}|² (α, β the
//! weights of the whole-step velocity; ¼ each for a constant step) — the energy of
//! the velocity jump across t_n, = Δt² |f|²/(8m) per node. Then K − J is the
//! kinetic energy the central-difference scheme conserves exactly with trapezoidal
//! work (for translation at constant Δt), so the residual R splits into
//!
//! * J: O((ωΔt)²/4) of the energy in the fastest modes. While the run is stable it
//!   is at most (2·safety)²/4 ≈ 0.81 of the energy (one mode at the limit holding all
//!   of it) and in practice small, except in the first milliseconds when penalty
//!   joints take up a sudden load and ring; when the run is unstable it grows without
//!   bound within a few steps.
//! * the drift R − J + J₀: the genuine integration error (changing Δt, the
//!   rigid-body rotation update, ...), small in a healthy run. At t = 0 the
//!   half-step start v_{½} = v₀ + ½Δt a₀ implies v_{−½} = v₀ − ½Δt a₀, so
//!   J₀ = ½ m |v_{½} − v₀|² (not 0): without it a sudden initial load would leave a
//!   permanent offset of that size in the balance.
//!
//! The run therefore stops when the drift exceeds the threshold or when J exceeds
//! the energy scale itself (a blow-up); `balance_error` reports the textbook |R|/scale.

/// The energy categories of nodal forces.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Category {
    /// Elastic and active element forces (solids, springs, muscle contractile and
    /// parallel-elastic parts, joint springs and penalty springs).
    Internal = 0,
    /// Viscous forces (dampers, muscle parallel damping, joint and penalty damping,
    /// solid bulk viscosity) and the dissipation of viscous solid materials (moved
    /// here from internal by [`Energy::dissipate`]).
    Damping = 1,
    /// Hourglass forces of solid elements.
    Hourglass = 2,
    /// Applied loads and constraint reactions (prescribed motion).
    External = 3,
    /// Normal penalty forces of contacts (their elastic energy; friction and
    /// contact damping are `Damping`).
    Contact = 4,
}

pub const CATEGORIES: usize = 5;

/// Every category, in index order.
pub const ALL_CATEGORIES: [Category; CATEGORIES] = [
    Category::Internal,
    Category::Damping,
    Category::Hourglass,
    Category::External,
    Category::Contact,
];

/// Energies at one time.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Energies {
    /// The time these values belong to.
    pub time: f64,
    pub kinetic: f64,
    /// Work done on the elements (elastic energy stored, minus the work muscles did;
    /// without what viscous solid materials dissipated, which is in `damping`).
    pub internal: f64,
    pub damping: f64,
    pub hourglass: f64,
    /// Work done on the model by loads and prescribed motions.
    pub external: f64,
    /// Energy stored in the contacts' penalty springs (the work done on them).
    pub contact: f64,
    /// |E_kin + E_int + E_damp + E_hg + E_contact − W_ext − E_kin0| / (largest energy magnitude so far).
    pub balance_error: f64,
    /// The velocity-jump energy J over the same scale (see the module doc).
    pub step_jump: f64,
    /// |R − J| / scale: the integration error proper (see the module doc).
    pub drift: f64,
}

/// Running energy account.
#[derive(Clone, Debug, Default)]
pub struct Energy {
    /// Accumulated work absorbed per category (for External: work done *by* it).
    accumulated: [f64; CATEGORIES],
    /// f_n·Δx_{n+½} of the last step (half of it belongs to the future).
    lookahead: [f64; CATEGORIES],
    initial_kinetic: Option<f64>,
    initial_jump: f64,
    scale: f64,
    pub current: Energies,
}

impl Energy {
    /// Adds, for one category, the power terms of step n: `before` = Σ f_n·Δx_{n−½},
    /// `after` = Σ f_n·Δx_{n+½}, with f the force *on* the nodes.
    pub fn add_work(&mut self, category: Category, before: f64, after: f64) {
        let c = category as usize;
        self.accumulated[c] += 0.5 * (before + after);
        self.lookahead[c] = after;
    }

    /// Books `amount` [J] of the internal forces' work as dissipated: moves it from
    /// internal to damping (a viscous material's internal forces do work that is
    /// partly stored, partly dissipated; only the material knows the split). Call
    /// before [`Self::close`] with the dissipation over the step that ended at t_n.
    pub fn dissipate(&mut self, amount: f64) {
        self.accumulated[Category::Internal as usize] += amount;
        self.accumulated[Category::Damping as usize] -= amount;
    }

    /// Closes step n: sets the energies at `time` from the whole-step kinetic energy
    /// and the velocity-jump energy J.
    pub fn close(&mut self, time: f64, kinetic: f64, jump: f64) {
        // Work up to t_n: the trapezoids of the steps before, without the half of
        // the step ahead that add_work already counted.
        let work = |c: Category| self.accumulated[c as usize] - 0.5 * self.lookahead[c as usize];
        if self.initial_kinetic.is_none() {
            self.initial_kinetic = Some(kinetic);
            self.initial_jump = jump;
        }
        let kinetic0 = self.initial_kinetic.unwrap_or(kinetic);
        // Forces on the nodes: the elements absorb minus their work.
        let internal = -work(Category::Internal);
        let damping = -work(Category::Damping);
        let hourglass = -work(Category::Hourglass);
        let external = work(Category::External);
        let contact = -work(Category::Contact);
        self.scale = self
            .scale
            .max(kinetic.abs())
            .max(internal.abs())
            .max(damping.abs())
            .max(hourglass.abs())
            .max(external.abs())
            .max(contact.abs())
            .max(kinetic0);
        let residual = kinetic + internal + damping + hourglass + contact - external - kinetic0;
        let relative = |x: f64| {
            if self.scale > 0.0 {
                x.abs() / self.scale
            } else {
                0.0
            }
        };
        // The conserved K − J starts from K₀ − J₀ (J₀ with the virtual v_{−½}).
        let (balance_error, step_jump, drift) = (
            relative(residual),
            relative(jump),
            relative(residual - jump + self.initial_jump),
        );
        self.current = Energies {
            time,
            kinetic,
            internal,
            damping,
            hourglass,
            external,
            contact,
            balance_error,
            step_jump,
            drift,
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_force_from_rest_balances_exactly() {
        // m = 1, f = 1, Δt = 0.1: v_{n+½} = (n+½)Δt, K(t_n) = ½ t_n², W(t_n) = f x_n = ½ t_n².
        let mut e = Energy::default();
        let dt = 0.1;
        let mut v_before = 0.0;
        for n in 0..20 {
            let dt_minus = if n == 0 { 0.0 } else { dt };
            let v_after = v_before + if n == 0 { 0.5 * dt } else { dt };
            e.add_work(Category::External, v_before * dt_minus, v_after * dt);
            let v_whole = if n == 0 {
                v_before
            } else {
                0.5 * (v_before + v_after)
            };
            let jump = if n == 0 {
                0.5 * (v_after - v_before) * (v_after - v_before)
            } else {
                0.5 * 0.25 * (v_after - v_before) * (v_after - v_before)
            };
            e.close(n as f64 * dt, 0.5 * v_whole * v_whole, jump);
            // Constant force: the whole-step kinetic energy is exact (J is the
            // O(Δt²) difference between it and the scheme's conserved ½ m v₋v₊).
            assert!(e.current.balance_error < 1e-12, "step {n}: {:?}", e.current);
            assert!(e.current.drift < 1e-12, "step {n}: {:?}", e.current);
            v_before = v_after;
        }
        assert!((e.current.external - 0.5 * 1.9f64.powi(2)).abs() < 1e-12);
    }
}
