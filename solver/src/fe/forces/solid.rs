//! Solid elements at run time: the hexahedron's internal, hourglass and
//! bulk-viscosity forces on its nodes, its stable step, and the viscous state of
//! a hyper-viscoelastic material.
//!
//! **When the viscous state advances.** The forces are evaluated at x_n for step n,
//! and again at the same state whenever something invalidates the cached forces
//! without moving the nodes (a new muscle activation; queries such as
//! `joint_report`, `element_force` or `record` only evaluate when the cache is
//! invalid, i.e. once per state). So an evaluation must not advance the Maxwell
//! stresses by itself. Each solid keeps a **committed** state (at x_{n−1}, the
//! state the last step started from) and a **trial** one: every evaluation at x_n
//! recomputes the trial from the committed state with the step that led to x_n,
//! Δt_{n−½} (`Simulation` passes its last step; 0 at t = 0), so evaluating twice
//! gives the same result; the step, once it has used the forces at x_n, commits
//! the trial ([`commit_viscous_states`]). An explicit commit rather than a
//! time-keyed rule keeps "once per step" visible in `Simulation::step_within`.

use crate::fe::elements::hex8::{Hex8, Hex8Error, Hex8Response, HourglassControl};
use crate::fe::energy::Category;
use crate::fe::error::SimError;
use crate::fe::forces::{Forces, State};
use crate::fe::materials::{
    ElementModuli, NeoHookeanLaw, OgdenProny, OgdenPronyStep, ViscousState,
};
use crate::fe::step::StableStep;

/// A solid's material at run time, with its state.
#[derive(Clone, Debug)]
pub(crate) enum SolidMaterial {
    NeoHookean(NeoHookeanLaw),
    /// Boxed (allocated once, at set-up): it is several times the size of the
    /// elastic law.
    OgdenProny(Box<ViscousSolid>),
}

/// A hyper-viscoelastic material with its committed and trial states.
#[derive(Clone, Debug)]
pub(crate) struct ViscousSolid {
    pub material: OgdenProny,
    /// `material.element_moduli()`, computed once.
    pub moduli: ElementModuli,
    /// The viscous state at the start of the current step (x_{n−1}).
    pub committed: ViscousState,
    /// The viscous state at the last evaluation (x_n), from `committed`.
    pub trial: ViscousState,
}

impl SolidMaterial {
    /// The Ogden–Prony material at rest (no Maxwell stress).
    pub(crate) fn ogden_prony(material: OgdenProny) -> SolidMaterial {
        let state = material.initial_state();
        SolidMaterial::OgdenProny(Box::new(ViscousSolid {
            moduli: material.element_moduli(),
            committed: state.clone(),
            trial: state,
            material,
        }))
    }
}

/// A hex8 element at run time.
#[derive(Clone, Debug)]
pub(crate) struct Solid {
    /// Index in the model's element list.
    pub element: usize,
    pub nodes: [usize; 8],
    pub hex: Hex8,
    pub material: SolidMaterial,
    pub hourglass: HourglassControl,
    /// Mass-scaling factor on the element's mass (1 = none).
    pub mass_factor: f64,
    /// Current volume / reference volume, at the last force evaluation.
    pub volume_ratio: f64,
}

impl Solid {
    /// Evaluates the element at nodal positions `x` and velocities `v`, `dt` after
    /// the committed viscous state (ignored by an elastic material); returns the
    /// response and the energy the material dissipated over `dt` [J].
    pub(crate) fn evaluate(
        &mut self,
        x: &[nalgebra::Vector3<f64>; 8],
        v: &[nalgebra::Vector3<f64>; 8],
        dt: f64,
    ) -> Result<(Hex8Response, f64), Hex8Error> {
        match &mut self.material {
            SolidMaterial::NeoHookean(law) => {
                let r = self.hex.compute_with(x, v, law, &self.hourglass)?;
                Ok((r, 0.0))
            }
            SolidMaterial::OgdenProny(viscous) => {
                let ViscousSolid {
                    material,
                    moduli,
                    committed,
                    trial,
                } = viscous.as_mut();
                // Same length: copies in place, no allocation.
                trial.maxwell.clone_from(&committed.maxwell);
                trial.dev_green = committed.dev_green;
                let mut law = OgdenPronyStep::new(material, *moduli, dt, trial);
                let r = self.hex.compute_with(x, v, &mut law, &self.hourglass)?;
                Ok((r, law.dissipated() * self.hex.volume()))
            }
        }
    }
}

/// Adds every solid's forces (the element returns f_int; the nodes receive −f_int,
/// split into internal, hourglass and damping parts) and limits the stable step.
/// `dt` is the step that led to this state (Δt_{n−½}, 0 at the start): the viscous
/// materials evaluate their trial state that long after the committed one, and
/// the energy their dashpots dissipated over it goes to `forces.solid_dissipation`.
pub(crate) fn add_solid_forces(
    solids: &mut [Solid],
    at: &State,
    dt: f64,
    forces: &mut Forces,
    stable: &mut StableStep,
) -> Result<(), SimError> {
    for solid in solids.iter_mut() {
        let xs = solid.nodes.map(|k| at.nodes.x[k]);
        let vs = solid.nodes.map(|k| at.nodes.v[k]);
        let (r, dissipated) = solid.evaluate(&xs, &vs, dt).map_err(|e| match e {
            Hex8Error::Inverted { jacobian } => SimError::InvertedElement {
                time: at.time,
                element: solid.element,
                jacobian,
            },
            other => SimError::Element {
                time: at.time,
                element: solid.element,
                reason: other.to_string(),
            },
        })?;
        forces.solid_dissipation += dissipated;
        for (i, &k) in solid.nodes.iter().enumerate() {
            let hg = r.hourglass_forces[i];
            let bulk = r.bulk_viscosity_forces[i];
            forces.nodal[Category::Internal as usize][k] -= r.forces[i] - hg - bulk;
            forces.nodal[Category::Hourglass as usize][k] -= hg;
            forces.nodal[Category::Damping as usize][k] -= bulk;
        }
        let element = solid.element;
        // The element-eigenvalue bound, not l/c: l/c exceeds the true limit for
        // ν ≳ 0.4 (soft tissue) and one-element-thick regions (docs/solid-element.md §4),
        // and an engine users trust must be stable at its default safety factor.
        // A mass-scaled element's step grows with the square root of its mass.
        let dt = r.critical_dt_bound * solid.mass_factor.sqrt();
        solid.volume_ratio = r.volume_ratio;
        stable.limit(dt, || format!("elements[{element}] (hex8)"));
    }
    Ok(())
}

/// Makes the trial viscous states (from the forces at x_n) the committed ones:
/// called once per step, after the step has used those forces.
pub(crate) fn commit_viscous_states(solids: &mut [Solid]) {
    for solid in solids.iter_mut() {
        if let SolidMaterial::OgdenProny(viscous) = &mut solid.material {
            let ViscousSolid {
                committed, trial, ..
            } = viscous.as_mut();
            std::mem::swap(committed, trial);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::materials::NeoHookean;
    use crate::fe::test_models::{evaluate_term, free_nodes, unit_cube};
    use nalgebra::Vector3;

    type V3 = Vector3<f64>;

    /// The unit cube as model element `element` with that mass-scaling factor, and
    /// its node positions.
    fn cube_solid(element: usize, mass_factor: f64) -> (Solid, Vec<V3>) {
        let (positions, connectivity) = unit_cube();
        let reference: [V3; 8] = connectivity.map(|k| positions[k]);
        let solid = Solid {
            element,
            nodes: connectivity,
            hex: Hex8::new(&reference).unwrap(),
            material: SolidMaterial::NeoHookean(NeoHookeanLaw::from(&NeoHookean {
                density: 1000.0,
                young: 1e6,
                poisson: 0.3,
            })),
            hourglass: HourglassControl::default(),
            mass_factor,
            volume_ratio: 1.0,
        };
        (solid, positions)
    }

    /// Evaluates the solid alone with its nodes at `x` (at rest) at `time`.
    fn evaluate(
        solid: Solid,
        x: &[V3],
        time: f64,
    ) -> Result<(Solid, Forces, StableStep), SimError> {
        let nodes = free_nodes(&x.iter().map(|p| (*p, 1.0)).collect::<Vec<_>>());
        let mut solids = [solid];
        let (forces, stable) = evaluate_term(&nodes, &[], time, |at, forces, stable| {
            add_solid_forces(&mut solids, at, 0.0, forces, stable)
        })?;
        let [solid] = solids;
        Ok((solid, forces, stable))
    }

    #[test]
    fn a_stretched_cube_pulls_back_and_its_forces_sum_to_zero() {
        // Stretching the top face up: the element resists, so the top nodes are pulled
        // down and the bottom nodes up; the internal forces of one element balance
        // (Σ f = 0, translation invariance). Its volume ratio is the stretch, 1.1.
        let (solid, mut x) = cube_solid(0, 1.0);
        for k in solid.nodes[4..].iter() {
            x[*k].z *= 1.1;
        }
        let (solid, forces, _) = evaluate(solid, &x, 0.0).unwrap();
        let internal = &forces.nodal[Category::Internal as usize];
        for &k in &solid.nodes[4..] {
            assert!(internal[k].z < 0.0, "top node {k}: {}", internal[k]);
        }
        for &k in &solid.nodes[..4] {
            assert!(internal[k].z > 0.0, "bottom node {k}: {}", internal[k]);
        }
        let sum: V3 = internal.iter().sum();
        assert!(sum.norm() < 1e-9 * internal[0].norm(), "{sum}");
        assert!((solid.volume_ratio - 1.1).abs() < 1e-12);
    }

    #[test]
    fn a_mass_scaled_solid_limits_the_step_by_the_root_of_its_factor() {
        // Δt_e ∝ sqrt(mass): four times the mass, twice the element's own bound.
        let (solid, x) = cube_solid(5, 4.0);
        let reference: [V3; 8] = solid.nodes.map(|k| x[k]);
        let mut probe = solid.clone();
        let (rest, _) = probe.evaluate(&reference, &[V3::zeros(); 8], 0.0).unwrap();
        let bound = rest.critical_dt_bound;
        let (_, _, stable) = evaluate(solid, &x, 0.0).unwrap();
        assert_eq!(stable.dt, 2.0 * bound);
        // Named by its index in the model's element list, not among the solids.
        assert_eq!(stable.limiting.as_deref(), Some("elements[5] (hex8)"));
    }

    #[test]
    fn an_inverted_solid_names_its_model_element() {
        // Pushing the top face through the bottom one: J < 0 at time t.
        let (solid, mut x) = cube_solid(3, 1.0);
        for k in solid.nodes[4..].iter() {
            x[*k].z = -1.0;
        }
        let err = evaluate(solid, &x, 0.25).unwrap_err();
        assert!(
            matches!(err, SimError::InvertedElement { element: 3, time, .. } if time == 0.25),
            "{err:?}"
        );
    }
}
