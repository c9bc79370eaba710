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

use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

use crate::fe::elements::hex8::{
    batch_pays, cauchy_stress, prefetch, von_mises, Hex8, Hex8Error, Hex8Forces, Hex8Scalars,
    HourglassControl, Nodal, Nodes4, LANES,
};
use crate::fe::error::SimError;
use crate::fe::forces::{Forces, State};
use crate::fe::materials::{
    ElementModuli, NeoHookeanLaw, OgdenProny, OgdenPronyStep, PronyFactors, ViscousState,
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
    /// The Prony factors of the last step evaluated over: the step is the same for
    /// every element and between most steps (sub-steps of a macro step are equal
    /// up to the last bits of (limit − t)/n), so they are recomputed only when it
    /// changes by more than [`STEP_FACTOR_TOLERANCE`].
    pub factors: PronyFactors,
}

impl SolidMaterial {
    /// The Ogden–Prony material at rest (no Maxwell stress).
    pub(crate) fn ogden_prony(material: OgdenProny) -> SolidMaterial {
        let state = material.initial_state();
        SolidMaterial::OgdenProny(Box::new(ViscousSolid {
            moduli: material.element_moduli(),
            committed: state.clone(),
            trial: state,
            factors: material.step_factors(0.0),
            material,
        }))
    }
}

/// A hex8 element at run time.
#[derive(Clone, Debug)]
pub(crate) struct Solid {
    /// Index in the model's element list.
    pub element: usize,
    /// The part it belongs to, if the model names one (for messages).
    pub part: Option<String>,
    pub nodes: [usize; 8],
    pub hex: Hex8,
    pub material: SolidMaterial,
    pub hourglass: HourglassControl,
    /// Mass-scaling factor on the element's mass (1 = none).
    pub mass_factor: f64,
    /// Current volume / reference volume, at the last force evaluation.
    pub volume_ratio: f64,
    /// The material's first Piola stress P [Pa] at the last force evaluation.
    pub stress: Matrix3<f64>,
    /// The deformation gradient F at the last force evaluation.
    pub deformation_gradient: Matrix3<f64>,
    /// The stored energy per unit reference volume W(F) [J/m³] at the last
    /// force evaluation.
    pub energy_density: f64,
    /// What the last evaluation gives the nodes (kept here so that the elements can
    /// be evaluated in parallel and their forces added in element order): its
    /// stable step and dissipated energy, or why it failed. The forces go to a
    /// buffer of the chunk being evaluated ([`SolidForceBuffers`]).
    pub evaluated: Result<Evaluated, Hex8Error>,
}

/// One element's stable step and the energy its material dissipated over the step.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Evaluated {
    pub dt: f64,
    pub dissipated: f64,
}

/// Relative change of the step below which a viscous solid keeps its Prony factors
/// (and integrates its Maxwell stresses over the step they were made for): the
/// equal sub-steps of one macro step differ by round-off, and a relative error of
/// 1e-9 in Δt changes e^(−βΔt) by βΔt·1e-9 ≈ 1e-11 for the flesh's fastest term.
const STEP_FACTOR_TOLERANCE: f64 = 1e-9;

/// Below this many solids the element loop runs on the calling thread: the work
/// per element (about a microsecond) does not pay for waking the thread pool.
const PARALLEL_MIN_SOLIDS: usize = 256;

/// Solids evaluated before their forces are added to the nodes. Each chunk costs
/// one fork–join, whose last task leaves the other cores idle for a moment: on
/// 10 000 solids and two cores, chunks of 2048 gave speed-ups of 1.79–1.83
/// against 1.74–1.81 for 512 (docs/benchmarks.md). Two chunks' forces
/// (2 × 2048 × 584 bytes) stay in the L3 cache.
const SCATTER_CHUNK: usize = 2048;

/// The last chunk's size (at most): its adding has no evaluation beside it, so
/// the other cores wait for it (with the chunk of 2048 solids, about 4 % of the
/// step of 10 000 on two cores).
const LAST_CHUNK: usize = 256;

/// Where the chunk that starts at solid `start` of `n` ends: [`SCATTER_CHUNK`]
/// solids, but the last [`LAST_CHUNK`] make a chunk of their own.
fn chunk_end(start: usize, n: usize) -> usize {
    if n - start <= LAST_CHUNK {
        n
    } else {
        (start + SCATTER_CHUNK).min(n - LAST_CHUNK)
    }
}

/// Solids per parallel task of the element loop (a multiple of [`LANES`]).
const SOLIDS_PER_TASK: usize = 32;

/// The solids' nodal forces of the chunk of [`SCATTER_CHUNK`] solids being
/// evaluated and of the one being added to the nodes (allocated on the first
/// evaluation, reused). Kept apart from the solids so that they stay in the
/// cache: written into each solid, a big mesh's forces would go to memory and
/// back every step.
#[derive(Clone, Debug, Default)]
pub(crate) struct SolidForceBuffers {
    chunks: [Vec<Hex8Forces>; 2],
}

impl SolidForceBuffers {
    /// Two buffers of `len` forces each.
    fn two(&mut self, len: usize) -> (&mut [Hex8Forces], &mut [Hex8Forces]) {
        for chunk in &mut self.chunks {
            if chunk.len() < len {
                chunk.resize(len, Hex8Forces::default());
            }
        }
        let [a, b] = &mut self.chunks;
        (&mut a[..len], &mut b[..len])
    }
}

type V3 = Vector3<f64>;

/// What a viewer shows of a hex8 element: its state at the centre at the last
/// force evaluation ([`crate::fe::Simulation::solid_state`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolidState {
    /// Cauchy (true) stress σ = P Fᵀ / J of the material [Pa] (the bulk
    /// viscosity's pressure and the hourglass forces are not part of it).
    pub cauchy: Matrix3<f64>,
    /// Von Mises equivalent stress of `cauchy` [Pa].
    pub von_mises: f64,
    /// Stored energy per unit reference volume W(F) [J/m³] (without the hourglass
    /// energy; for a viscous material it includes its Maxwell springs' energy).
    pub strain_energy_density: f64,
    /// J = det F: current / reference volume.
    pub volume_ratio: f64,
}

impl SolidState {
    /// The state of first Piola stress `p` at `f` with energy density `energy_density`.
    pub fn new(p: &Matrix3<f64>, f: &Matrix3<f64>, energy_density: f64) -> SolidState {
        let cauchy = cauchy_stress(p, f);
        SolidState {
            cauchy,
            von_mises: von_mises(&cauchy),
            strain_energy_density: energy_density,
            volume_ratio: f.determinant(),
        }
    }
}

impl Solid {
    /// A solid at rest in its reference configuration (F = I, no stress).
    pub(crate) fn new(
        element: usize,
        nodes: [usize; 8],
        hex: Hex8,
        material: SolidMaterial,
        hourglass: HourglassControl,
    ) -> Solid {
        Solid {
            element,
            part: None,
            nodes,
            hex,
            material,
            hourglass,
            mass_factor: 1.0,
            volume_ratio: 1.0,
            stress: Matrix3::zeros(),
            deformation_gradient: Matrix3::identity(),
            energy_density: 0.0,
            evaluated: Ok(Evaluated::default()),
        }
    }

    /// The element's state at the last force evaluation. σ is computed here, not
    /// per evaluation: the step only keeps P and F.
    pub(crate) fn state(&self) -> SolidState {
        SolidState::new(
            &self.stress,
            &self.deformation_gradient,
            self.energy_density,
        )
    }

    /// Evaluates the element at nodal positions `x` and velocities `v`, `dt` after
    /// the committed viscous state (ignored by an elastic material), writing the
    /// element's internal forces f_int by part into `forces` (the nodes receive
    /// −f: stress → internal, hourglass → hourglass, bulk viscosity → damping);
    /// returns the rest of the response and the energy the material dissipated
    /// over `dt` [J].
    pub(crate) fn evaluate(
        &mut self,
        x: &Nodal,
        v: &Nodal,
        dt: f64,
        forces: &mut Hex8Forces,
    ) -> Result<(Hex8Scalars, f64), Hex8Error> {
        match &mut self.material {
            SolidMaterial::NeoHookean(law) => {
                let r = self.hex.evaluate(x, v, law, &self.hourglass, forces)?;
                Ok((r, 0.0))
            }
            SolidMaterial::OgdenProny(viscous) => {
                let ViscousSolid {
                    material,
                    moduli,
                    committed,
                    trial,
                    factors,
                } = viscous.as_mut();
                trial.copy_from(committed);
                if (factors.dt - dt).abs() > STEP_FACTOR_TOLERANCE * dt {
                    *factors = material.step_factors(dt);
                }
                let mut law = OgdenPronyStep::new(material, *moduli, factors, trial);
                let r = self.hex.evaluate(x, v, &mut law, &self.hourglass, forces)?;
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
    buffers: &mut SolidForceBuffers,
    at: &State,
    dt: f64,
    forces: &mut Forces,
    stable: &mut StableStep,
) -> Result<(), SimError> {
    // A chunk of solids at a time: its elements are evaluated (on every core for
    // a big mesh), then, on one thread and in element order, their errors,
    // dissipation and stable steps are accounted and their forces subtracted from
    // the nodes. Every node thus sums its elements' forces in element order, the
    // same bits whatever the number of threads. On more than one thread the
    // chunks are pipelined: while chunk c is evaluated on the other cores, the
    // thread that adds takes chunk c − 1 (its forces are in the other buffer),
    // so the adding is not a serial section, and each chunk costs one fork–join.
    // The solids go to the element kernel in groups of `LANES` (the batch kernel
    // for a group of Neo-Hookean solids, the same bits as one at a time).
    if solids.is_empty() {
        return Ok(());
    }
    let n = solids.len();
    let parallel = n >= PARALLEL_MIN_SOLIDS && rayon::current_num_threads() > 1;
    let (mut current, mut previous) = buffers.two(SCATTER_CHUNK.min(n));
    let evaluate = |solids: &mut [Solid], buffer: &mut [Hex8Forces]| {
        if parallel {
            solids
                .par_chunks_mut(SOLIDS_PER_TASK)
                .zip(buffer.par_chunks_mut(SOLIDS_PER_TASK))
                .for_each(|(solids, buffer)| evaluate_task(solids, buffer, at, dt));
        } else {
            evaluate_task(solids, buffer, at, dt);
        }
    };
    let add =
        |solids: &[Solid], buffer: &[Hex8Forces], forces: &mut Forces, stable: &mut StableStep| {
            solids.iter().zip(buffer).try_for_each(|(solid, f)| {
                account(solid, at, forces, stable)?;
                scatter_subtract(solid, f, forces);
                Ok(())
            })
        };
    // `start..end`: the chunk to evaluate; `added..start`: evaluated, not added.
    let (mut added, mut start) = (0, 0);
    while added < n {
        let end = chunk_end(start, n);
        let (done, rest) = solids.split_at_mut(start);
        let (waiting, next) = (&done[added..], &mut rest[..end - start]);
        let buffer = &mut current[..next.len()];
        let result = if !parallel {
            // One thread: evaluate, then add, chunk by chunk.
            evaluate(next, buffer);
            add(next, buffer, forces, stable)
        } else {
            let waiting_forces = &previous[..waiting.len()];
            rayon::join(
                || add(waiting, waiting_forces, forces, stable),
                || evaluate(next, buffer),
            )
            .0
        };
        if let Err(e) = result {
            // Every element still reports its state at x_n, as when all were
            // evaluated before any was added.
            for rest in solids[end..].chunks_mut(SCATTER_CHUNK) {
                evaluate(rest, &mut current[..rest.len()]);
            }
            return Err(e);
        }
        (added, start) = if parallel { (start, end) } else { (end, end) };
        std::mem::swap(&mut current, &mut previous);
    }
    Ok(())
}

/// The nodes receive −f of a solid's nodal forces `f`.
#[inline]
fn scatter_subtract(solid: &Solid, f: &Hex8Forces, forces: &mut Forces) {
    let [internal, damping, hourglass, ..] = &mut forces.nodal;
    for (i, &k) in solid.nodes.iter().enumerate() {
        internal[k] -= V3::new(f.stress[0][i], f.stress[1][i], f.stress[2][i]);
        hourglass[k] -= V3::new(f.hourglass[0][i], f.hourglass[1][i], f.hourglass[2][i]);
        // Not compressing: the bulk-viscosity forces are zero, and subtracting zero
        // changes no sum.
        if f.compressing {
            let b = &f.bulk_viscosity;
            damping[k] -= V3::new(b[0][i], b[1][i], b[2][i]);
        }
    }
}

/// Adds one evaluated solid's dissipation and limits the step, or turns its
/// evaluation error into the engine's (naming element and time).
#[inline]
fn account(
    solid: &Solid,
    at: &State,
    forces: &mut Forces,
    stable: &mut StableStep,
) -> Result<(), SimError> {
    let element = solid.element;
    let evaluated = solid.evaluated.as_ref().map_err(|e| match *e {
        Hex8Error::Inverted { jacobian } => SimError::InvertedElement {
            time: at.time,
            element,
            part: solid.part.clone(),
            jacobian,
        },
        ref other => SimError::Element {
            time: at.time,
            element,
            reason: other.to_string(),
        },
    })?;
    forces.solid_dissipation += evaluated.dissipated;
    stable.limit(evaluated.dt, || format!("elements[{element}] (hex8)"));
    Ok(())
}

impl Solid {
    /// Evaluates the element at the state `at` (`dt` after its committed viscous
    /// state) and keeps the result in `evaluated` and the state fields; the error,
    /// if any, is turned into the engine's (naming element and time) by the caller.
    fn evaluate_at(&mut self, at: &State, dt: f64, forces: &mut Hex8Forces) {
        let (xs, vs) = (
            gather(&at.nodes.x, &self.nodes),
            gather(&at.nodes.v, &self.nodes),
        );
        let r = self.evaluate(&xs, &vs, dt, forces);
        self.record(r);
    }

    /// Asks for the data an evaluation reads and writes to be brought into the
    /// cache (no effect on any result).
    #[inline]
    fn prefetch(&self) {
        self.hex.prefetch();
        prefetch(&self.nodes);
        prefetch(&self.material);
    }

    /// The Neo-Hookean law and what else the batch kernel needs of this solid, or
    /// None for another material.
    #[inline]
    fn batch_parts(&mut self) -> Option<BatchParts<'_>> {
        match &mut self.material {
            SolidMaterial::NeoHookean(law) => Some((&self.hex, law, &self.hourglass, &self.nodes)),
            SolidMaterial::OgdenProny(_) => None,
        }
    }

    /// Keeps an evaluation's result (see [`Self::evaluate_at`]).
    #[inline]
    fn record(&mut self, r: Result<(Hex8Scalars, f64), Hex8Error>) {
        self.evaluated = match r {
            Err(e) => Err(e),
            Ok((r, dissipated)) => {
                let f = Evaluated {
                    // The element-eigenvalue bound, not l/c: l/c exceeds the true limit
                    // for ν ≳ 0.4 (soft tissue) and one-element-thick regions
                    // (docs/solid-element.md §4), and an engine users trust must be
                    // stable at its default safety factor. A mass-scaled element's
                    // step grows with the square root of its mass.
                    dt: r.critical_dt_bound * self.mass_factor.sqrt(),
                    dissipated,
                };
                self.volume_ratio = r.volume_ratio;
                self.stress = r.stress;
                self.deformation_gradient = r.deformation_gradient;
                self.energy_density = r.energy_density;
                Ok(f)
            }
        };
    }
}

/// A Neo-Hookean solid's element, law, hourglass control and nodes, borrowed
/// apart for the batch kernel.
type BatchParts<'a> = (
    &'a Hex8,
    &'a mut NeoHookeanLaw,
    &'a HourglassControl,
    &'a [usize; 8],
);

/// Evaluates `solids` in order (as [`Solid::evaluate_at`] each, their forces
/// into `forces`, one per solid), [`LANES`] at a time ([`evaluate_group_at`]),
/// asking the processor for the next group's data while one is evaluated: a
/// solid is about 1.5 kB, a big mesh's do not stay in the cache from step to
/// step, and the batch kernel is fast enough to wait for them (measured:
/// docs/benchmarks.md).
fn evaluate_task(solids: &mut [Solid], forces: &mut [Hex8Forces], at: &State, dt: f64) {
    debug_assert_eq!(solids.len(), forces.len());
    let (mut rest, mut rest_forces) = (solids, forces);
    while !rest.is_empty() {
        let take = LANES.min(rest.len());
        let (group, tail) = rest.split_at_mut(take);
        let (group_forces, tail_forces) = rest_forces.split_at_mut(take);
        for next in tail.iter().take(LANES) {
            next.prefetch();
        }
        evaluate_group_at(group, group_forces, at, dt);
        (rest, rest_forces) = (tail, tail_forces);
    }
}

/// Evaluates a group of up to [`LANES`] solids (as [`Solid::evaluate_at`] each):
/// a full group of Neo-Hookean solids in one call of the batch kernel
/// (`Hex8::evaluate4`, whose chains of dependent operations then overlap) where
/// that pays (`hex8::batch_pays`: with AVX2), any other group — a viscous
/// material, the mesh's last few solids, a processor without AVX2 — one solid at
/// a time. The results are the same bits either way (`hex8/batch.rs`). The
/// Ogden–Prony law costs several times the element kernel, so batching its
/// solids would gain little.
fn evaluate_group_at(group: &mut [Solid], forces: &mut [Hex8Forces], at: &State, dt: f64) {
    if let (Ok(four), Ok(four_forces)) = (
        <&mut [Solid; LANES]>::try_from(&mut *group),
        <&mut [Hex8Forces; LANES]>::try_from(&mut *forces),
    ) {
        if batch_pays()
            && four
                .iter()
                .all(|s| matches!(s.material, SolidMaterial::NeoHookean(_)))
        {
            evaluate4_at(four, four_forces, at);
            return;
        }
    }
    for (solid, forces) in group.iter_mut().zip(forces) {
        solid.evaluate_at(at, dt, forces);
    }
}

/// Four Neo-Hookean solids by the batch kernel (which gathers their nodes).
#[inline]
fn evaluate4_at(four: &mut [Solid; LANES], forces: &mut [Hex8Forces; LANES], at: &State) {
    let [a, b, c, d] = four;
    let (Some(a), Some(b), Some(c), Some(d)) = (
        a.batch_parts(),
        b.batch_parts(),
        c.batch_parts(),
        d.batch_parts(),
    ) else {
        unreachable!("the caller checked the materials");
    };
    let mut out = [Hex8Scalars::default(); LANES];
    let [o0, o1, o2, o3] = &mut out;
    let errors = Hex8::evaluate4(
        [a.0, b.0, c.0, d.0],
        Nodes4::Gather {
            nodes: [a.3, b.3, c.3, d.3],
            x: &at.nodes.x,
            v: &at.nodes.v,
        },
        [a.1, b.1, c.1, d.1],
        [a.2, b.2, c.2, d.2],
        forces.each_mut(),
        [o0, o1, o2, o3],
    );
    for ((solid, r), out) in four.iter_mut().zip(errors).zip(&out) {
        solid.record(r.map(|()| (*out, 0.0)));
    }
}

/// The element's nodal vectors out of the model's, as structure of arrays.
#[inline]
fn gather(all: &[Vector3<f64>], nodes: &[usize; 8]) -> Nodal {
    let mut n = [[0.0; 8]; 3];
    for (i, &k) in nodes.iter().enumerate() {
        let p = &all[k];
        n[0][i] = p.x;
        n[1][i] = p.y;
        n[2][i] = p.z;
    }
    n
}

/// Makes the trial viscous states (from the forces at x_n) the committed ones:
/// called once per step, after the step has used those forces.
/// On every core for a big mesh: the loop touches every solid, a serial section
/// of every step otherwise.
pub(crate) fn commit_viscous_states(solids: &mut [Solid]) {
    let commit = |solid: &mut Solid| {
        if let SolidMaterial::OgdenProny(viscous) = &mut solid.material {
            let ViscousSolid {
                committed, trial, ..
            } = viscous.as_mut();
            std::mem::swap(committed, trial);
        }
    };
    if solids.len() >= PARALLEL_MIN_SOLIDS {
        solids.par_iter_mut().with_min_len(512).for_each(commit);
    } else {
        solids.iter_mut().for_each(commit);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::assembly::Nodes;
    use crate::fe::elements::hex8::to_nodal;
    use crate::fe::energy::Category;
    use crate::fe::materials::NeoHookean;
    use crate::fe::mesh;
    use crate::fe::test_models::{evaluate_term, free_nodes, unit_cube};
    use nalgebra::Vector3;

    type V3 = Vector3<f64>;

    /// The unit cube as model element `element` with that mass-scaling factor, and
    /// its node positions.
    fn cube_solid(element: usize, mass_factor: f64) -> (Solid, Vec<V3>) {
        let (positions, connectivity) = unit_cube();
        let reference: [V3; 8] = connectivity.map(|k| positions[k]);
        let mut solid = Solid::new(
            element,
            connectivity,
            Hex8::new(&reference).unwrap(),
            SolidMaterial::NeoHookean(NeoHookeanLaw::from(&NeoHookean {
                density: 1000.0,
                young: 1e6,
                poisson: 0.3,
            })),
            HourglassControl::default(),
        );
        solid.mass_factor = mass_factor;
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
            add_solid_forces(
                &mut solids,
                &mut SolidForceBuffers::default(),
                at,
                0.0,
                forces,
                stable,
            )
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

    /// The cube's Lamé constants: E = 1e6 Pa, ν = 0.3.
    fn lame() -> (f64, f64) {
        let (e, nu) = (1e6, 0.3);
        (
            e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)),
            e / (2.0 * (1.0 + nu)),
        )
    }

    /// The unit cube evaluated with its nodes at F·X (a homogeneous deformation).
    fn deformed_state(f: Matrix3<f64>) -> SolidState {
        let (solid, x) = cube_solid(0, 1.0);
        let x: Vec<V3> = x.iter().map(|p| f * p).collect();
        let (solid, _, _) = evaluate(solid, &x, 0.0).unwrap();
        solid.state()
    }

    #[test]
    fn a_cube_in_uniaxial_stretch_reports_the_neo_hookean_cauchy_stress() {
        // F = diag(s, 1, 1), J = s. By hand from P = μ(F − F⁻ᵀ) + λ ln J F⁻ᵀ:
        // σ = P Fᵀ/J = [μ(FFᵀ − I) + λ ln J I]/J, so
        // σ₁₁ = (μ(s² − 1) + λ ln s)/s, σ₂₂ = σ₃₃ = λ ln s / s, no shear; von Mises
        // |σ₁₁ − σ₂₂| = μ(s² − 1)/s; W = μ/2 (s² − 1) − μ ln s + λ/2 ln² s.
        let s = 1.1_f64;
        let (lambda, mu) = lame();
        let state = deformed_state(Matrix3::from_diagonal(&V3::new(s, 1.0, 1.0)));
        let s11 = (mu * (s * s - 1.0) + lambda * s.ln()) / s;
        let s22 = lambda * s.ln() / s;
        let expected = Matrix3::from_diagonal(&V3::new(s11, s22, s22));
        assert!(
            (state.cauchy - expected).norm() < 1e-9 * s11,
            "{} vs {expected}",
            state.cauchy
        );
        let vm = mu * (s * s - 1.0) / s;
        assert!((state.von_mises - vm).abs() < 1e-9 * vm);
        assert!(
            (state.von_mises - (state.cauchy[(0, 0)] - state.cauchy[(1, 1)]).abs()).abs() < 1e-6
        );
        let w = 0.5 * mu * (s * s - 1.0) - mu * s.ln() + 0.5 * lambda * s.ln().powi(2);
        assert!((state.strain_energy_density - w).abs() < 1e-9 * w);
        assert!((state.volume_ratio - s).abs() < 1e-12);
    }

    #[test]
    fn a_cube_in_simple_shear_reports_its_shear_stress_and_von_mises() {
        // F = I + γ e₁⊗e₂, J = 1: σ = μ(B − I), B = FFᵀ, so σ₁₂ = μγ, σ₁₁ = μγ²,
        // the rest 0; von Mises √(σ₁₁² + 3σ₁₂²) (√3 τ in the small-strain limit);
        // W = μγ²/2.
        let gamma = 0.2;
        let (_, mu) = lame();
        let mut f = Matrix3::identity();
        f[(0, 1)] = gamma;
        let state = deformed_state(f);
        let (t, a) = (mu * gamma, mu * gamma * gamma);
        let mut expected = Matrix3::zeros();
        expected[(0, 1)] = t;
        expected[(1, 0)] = t;
        expected[(0, 0)] = a;
        assert!(
            (state.cauchy - expected).norm() < 1e-9 * t,
            "{} vs {expected}",
            state.cauchy
        );
        let vm = (a * a + 3.0 * t * t).sqrt();
        assert!((state.von_mises - vm).abs() < 1e-9 * vm);
        assert!((state.strain_energy_density - 0.5 * mu * gamma * gamma).abs() < 1e-9 * mu);
        assert!((state.volume_ratio - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_mass_scaled_solid_limits_the_step_by_the_root_of_its_factor() {
        // Δt_e ∝ sqrt(mass): four times the mass, twice the element's own bound.
        let (solid, x) = cube_solid(5, 4.0);
        let reference: [V3; 8] = solid.nodes.map(|k| x[k]);
        let mut probe = solid.clone();
        let (rest, _) = probe
            .evaluate(
                &to_nodal(&reference),
                &[[0.0; 8]; 3],
                0.0,
                &mut Hex8Forces::default(),
            )
            .unwrap();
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

    /// A row of `n` unit cubes (`mesh::block`) as model elements 0, 1, …: every
    /// eighth's sixth and seventh of the flesh's Ogden–Prony, the others
    /// Neo-Hookean, every third with hourglass control halved; the nodes moved
    /// and moving (seeded), so that each solid does all its work.
    fn row_of_solids(n: usize) -> (Vec<Solid>, Nodes) {
        let (positions, elements) =
            mesh::block(V3::zeros(), V3::new(n as f64, 1.0, 1.0), [n, 1, 1]);
        let solids = elements
            .iter()
            .enumerate()
            .map(|(e, c)| {
                let material = if e % 8 == 5 || e % 8 == 6 {
                    SolidMaterial::ogden_prony(OgdenProny::viva_plus_flesh())
                } else {
                    SolidMaterial::NeoHookean(NeoHookeanLaw::from(&NeoHookean {
                        density: 1000.0,
                        young: 1e6 * (1.0 + 0.1 * e as f64),
                        poisson: 0.3,
                    }))
                };
                let coefficient = if e % 3 == 0 { 0.5 } else { 1.0 };
                Solid::new(
                    e,
                    *c,
                    Hex8::new(&c.map(|k| positions[k])).unwrap(),
                    material,
                    HourglassControl { coefficient },
                )
            })
            .collect();
        let wave = |k: usize, s: f64| (s * (k as f64 + 1.0)).sin();
        let moved: Vec<(V3, f64)> = positions
            .iter()
            .enumerate()
            .map(|(k, p)| {
                (
                    p + V3::new(wave(k, 1.3), wave(k, 2.1), wave(k, 0.7)) * 0.03,
                    1.0,
                )
            })
            .collect();
        let mut nodes = free_nodes(&moved);
        for (k, v) in nodes.v.iter_mut().enumerate() {
            *v = V3::new(wave(k, 0.9), wave(k, 1.7), wave(k, 2.9)) * 0.5;
        }
        (solids, nodes)
    }

    /// Every float of a solid's last evaluation, its forces `f` and what the
    /// solid keeps ([`solid_bits`]), as bits.
    fn evaluation_bits(s: &Solid, f: &Hex8Forces) -> (Vec<u64>, bool, SolidBits) {
        let b: Vec<f64> = [f.stress, f.hourglass, f.bulk_viscosity]
            .iter()
            .flatten()
            .flatten()
            .copied()
            .collect();
        (
            b.into_iter().map(f64::to_bits).collect(),
            f.compressing,
            solid_bits(s),
        )
    }

    type SolidBits = (Vec<u64>, Result<(u64, u64), Hex8Error>);

    /// Every float a solid keeps of its last evaluation, as bits.
    fn solid_bits(s: &Solid) -> SolidBits {
        let mut b: Vec<f64> = s.stress.iter().copied().collect();
        b.extend(s.deformation_gradient.iter());
        b.extend([s.volume_ratio, s.energy_density]);
        if let SolidMaterial::OgdenProny(viscous) = &s.material {
            b.extend(viscous.trial.maxwell.iter().flat_map(|m| m.iter()));
        }
        let evaluated = s
            .evaluated
            .clone()
            .map(|e| (e.dt.to_bits(), e.dissipated.to_bits()));
        (b.into_iter().map(f64::to_bits).collect(), evaluated)
    }

    #[test]
    fn solids_in_groups_give_the_bits_of_one_at_a_time() {
        // 19 solids: full groups of Neo-Hookean ones (the batch kernel), groups
        // with Ogden–Prony ones (one at a time, both kinds) and a last group of
        // three. Independent value: `Solid::evaluate_at`, solid by solid.
        let (solids, nodes) = row_of_solids(19);
        let dt = 1e-4;
        evaluate_term(&nodes, &[], 0.0, |at, _, _| {
            let mut grouped = solids.clone();
            let mut grouped_forces = vec![Hex8Forces::default(); solids.len()];
            evaluate_task(&mut grouped, &mut grouped_forces, at, dt);
            let mut single = solids.clone();
            let mut single_forces = vec![Hex8Forces::default(); solids.len()];
            for (solid, f) in single.iter_mut().zip(&mut single_forces) {
                solid.evaluate_at(at, dt, f);
            }
            let (grouped, single) = (
                grouped.iter().zip(&grouped_forces),
                single.iter().zip(&single_forces),
            );
            for ((a, fa), (b, fb)) in grouped.zip(single) {
                assert_eq!(
                    evaluation_bits(a, fa),
                    evaluation_bits(b, fb),
                    "solid {}",
                    a.element
                );
                assert!(a.evaluated.is_ok());
            }
            Ok(())
        })
        .unwrap();
        // The batch kernel did see full Neo-Hookean groups (0–3, 8–11) and the
        // Ogden–Prony ones made groups 4–7 and 12–15 go one at a time.
        let neo = |s: &Solid| matches!(s.material, SolidMaterial::NeoHookean(_));
        assert!(solids[..4].iter().all(neo) && !solids[4..8].iter().all(neo));
    }

    #[test]
    fn an_inverted_solid_in_a_group_names_its_model_element() {
        // Four Neo-Hookean solids evaluated by the batch kernel, one of them pushed
        // inside out: the engine's error names that element with the Jacobian the
        // one-element kernel reports.
        let (mut solids, mut nodes) = row_of_solids(4);
        for solid in solids.iter_mut() {
            solid.material = SolidMaterial::NeoHookean(NeoHookeanLaw::from(&NeoHookean {
                density: 1000.0,
                young: 1e6,
                poisson: 0.3,
            }));
        }
        // Element 2's far face (ξ = +1, nodes 1, 2, 5, 6) pulled back through
        // its near one; element 3, which shares that face, is only stretched.
        let far = [1, 2, 5, 6].map(|i| solids[2].nodes[i]);
        for k in far {
            nodes.x[k].x = 1.5;
        }
        let mut probe = solids[2].clone();
        evaluate_term(&nodes, &[], 0.5, |at, _, _| {
            probe.evaluate_at(at, 0.0, &mut Hex8Forces::default());
            Ok(())
        })
        .unwrap();
        let Err(Hex8Error::Inverted { jacobian }) = probe.evaluated else {
            panic!(
                "element 2 must be inverted on its own: {:?}",
                probe.evaluated
            );
        };
        let mut buffers = SolidForceBuffers::default();
        let err = evaluate_term(&nodes, &[], 0.5, |at, forces, stable| {
            add_solid_forces(&mut solids, &mut buffers, at, 0.0, forces, stable)
        })
        .unwrap_err();
        assert!(
            matches!(
                err,
                SimError::InvertedElement { element: 2, time, jacobian: j, .. }
                    if time == 0.5 && j.to_bits() == jacobian.to_bits()
            ),
            "{err:?}"
        );
    }

    #[test]
    fn a_pipelined_mesh_fails_at_its_first_inverted_solid_with_every_solid_evaluated() {
        // More than two chunks of solids: on two threads chunk c is evaluated
        // while c − 1 is added. Two solids pushed inside out, in the second and
        // the third chunk: the error names the first (found while the third chunk
        // was being evaluated). Independent values: every solid as evaluated on
        // its own at the same state (so each reports its state at x_n, even
        // those after the error), and the forces added before the error as on one
        // thread (the same solids, in the same order).
        let n = 2 * SCATTER_CHUNK + 100;
        let (solids, mut nodes) = row_of_solids(n);
        let (first, second) = (SCATTER_CHUNK + 10, 2 * SCATTER_CHUNK + 50);
        for e in [first, second] {
            // Its far face (ξ = +1) pulled back through its near one (x = e).
            for i in [1, 2, 5, 6] {
                nodes.x[solids[e].nodes[i]].x = e as f64 - 0.5;
            }
        }
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut solids = solids.clone();
            let mut kept = None;
            pool.install(|| {
                evaluate_term(&nodes, &[], 0.5, |at, forces, stable| {
                    let mut buffers = SolidForceBuffers::default();
                    let r = add_solid_forces(&mut solids, &mut buffers, at, 1e-4, forces, stable);
                    kept = Some((r, forces.nodal[..3].to_vec()));
                    Ok(())
                })
                .unwrap()
            });
            let (r, nodal) = kept.unwrap();
            (solids, r, nodal)
        };
        let (one, one_result, one_nodal) = run(1);
        let (two, two_result, two_nodal) = run(2);
        for r in [&one_result, &two_result] {
            assert!(
                matches!(r, Err(SimError::InvertedElement { element, .. }) if *element == first),
                "{r:?}"
            );
        }
        let bits = |v: &[Vec<V3>]| -> Vec<u64> {
            v.iter()
                .flatten()
                .flat_map(|p| p.iter().map(|c| c.to_bits()))
                .collect()
        };
        assert_eq!(bits(&one_nodal), bits(&two_nodal));
        assert!(one_nodal[0].iter().any(|f| f.norm() > 0.0));
        evaluate_term(&nodes, &[], 0.5, |at, _, _| {
            for (e, (a, b)) in one.iter().zip(&two).enumerate() {
                let mut alone = solids[e].clone();
                alone.evaluate_at(at, 1e-4, &mut Hex8Forces::default());
                assert_eq!(solid_bits(a), solid_bits(&alone), "solid {e}, one thread");
                assert_eq!(solid_bits(b), solid_bits(&alone), "solid {e}, two threads");
            }
            Ok(())
        })
        .unwrap();
        assert!(two[second].evaluated.is_err() && two[n - 1].volume_ratio != 1.0);
    }

    #[test]
    fn the_chunks_cover_the_solids_in_order_and_the_last_is_small() {
        // Independent statement of `chunk_end`'s contract: consecutive, non-empty,
        // at most `SCATTER_CHUNK` each, the last at most `LAST_CHUNK`.
        for n in [1, 255, 256, 257, 2047, 2048, 2304, 2305, 4196, 10_000] {
            let mut ends = vec![];
            let mut start = 0;
            while start < n {
                let end = chunk_end(start, n);
                assert!(
                    end > start && end - start <= SCATTER_CHUNK,
                    "{n}: {start}..{end}"
                );
                ends.push(end);
                start = end;
            }
            assert_eq!(start, n);
            let last = ends.len().checked_sub(2).map_or(0, |i| ends[i]);
            assert!(n - last <= LAST_CHUNK, "{n}: last chunk {last}..{n}");
        }
    }
}
