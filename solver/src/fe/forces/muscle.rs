//! Muscles at run time: the Hill-type law (`elements/muscle.rs`) along each
//! muscle's polyline path, its tension on the path points, and its stable step.

use nalgebra::Vector3;
use rayon::prelude::*;

use crate::fe::elements::muscle::{
    muscle_parts, polyline, LawConstants, MuscleGeometry, MuscleMaterial, MuscleState, PathPoint,
};
use crate::fe::error::SimError;
use crate::fe::forces::{Forces, PointRef, State};
use crate::fe::joints::oscillator_dt;
use crate::fe::step::{inverse_mass, StableStep};

type V3 = Vector3<f64>;

/// A muscle element at run time.
#[derive(Clone, Debug)]
pub struct Muscle {
    /// Index in the model's element list.
    pub element: usize,
    pub name: String,
    /// Material (group) name.
    pub group: String,
    pub path: Vec<PointRef>,
    pub material: MuscleMaterial,
    pub geometry: MuscleGeometry,
    /// The law's reciprocals of `material` and `geometry` (`LawConstants::new`).
    pub constants: LawConstants,
    pub activation: f64,
    /// At the last force evaluation: length [m], lengthening velocity [m/s], response.
    pub length: f64,
    pub velocity: f64,
    pub state: MuscleState,
    /// The path at the last force evaluation, when the muscles are evaluated in
    /// parallel (empty otherwise: one buffer serves them all).
    pub evaluated: MusclePath,
}

/// What a muscle's evaluation gives its path points: the points' states, ∂l/∂x
/// at each, and the muscle's stable step, or None when two consecutive points
/// coincide (buffers reused from step to step).
#[derive(Clone, Debug, Default)]
pub struct MusclePath {
    points: Vec<PathPoint>,
    gradients: Vec<V3>,
    dt: Option<f64>,
}

/// Below this many muscles they are evaluated on the calling thread, each right
/// before its forces are added, into one buffer that stays in the cache. Measured
/// on two cores (`step_1000_muscles` of `benches/elements.rs` with 1 000 and
/// 4 000 muscles, docs/benchmarks.md): 103 µs a step on one thread against
/// 122 µs on two for 1 000 muscles, 565 µs against 419 µs for 4 000.
const PARALLEL_MIN_MUSCLES: usize = 2048;

/// Muscles per parallel task.
const MUSCLES_PER_TASK: usize = 64;

/// Adds every muscle's tension to its path points (split into the contractile and
/// parallel-elastic part, internal, and the parallel damping, damping) and limits
/// the stable step. `scratch` is a reused buffer. For many muscles each is first
/// evaluated on its own, on every core, into a buffer of its own; either way the
/// forces are added and the steps taken on this thread in element order: the
/// same bits whatever the number of threads. A path whose points coincide fails
/// the run naming the first such muscle.
pub(crate) fn add_muscle_forces(
    muscles: &mut [Muscle],
    at: &State,
    forces: &mut Forces,
    stable: &mut StableStep,
    scratch: &mut MusclePath,
) -> Result<(), SimError> {
    if muscles.len() >= PARALLEL_MIN_MUSCLES && rayon::current_num_threads() > 1 {
        muscles
            .par_iter_mut()
            .with_min_len(MUSCLES_PER_TASK)
            .for_each(|m| {
                let mut path = std::mem::take(&mut m.evaluated);
                m.evaluate(at, &mut path);
                m.evaluated = path;
            });
        return muscles
            .iter()
            .try_for_each(|m| m.add(&m.evaluated, at, forces, stable));
    }
    for m in muscles.iter_mut() {
        m.evaluate(at, scratch);
        m.add(scratch, at, forces, stable)?;
    }
    Ok(())
}

impl Muscle {
    /// The muscle at the state `at`: its path into `path`, its length, velocity
    /// and law response into the muscle (unchanged if its path's points
    /// coincide).
    fn evaluate(&mut self, at: &State, path: &mut MusclePath) {
        let MusclePath {
            points,
            gradients,
            dt,
        } = path;
        points.clear();
        points.extend(self.path.iter().map(|p| p.state(at.nodes, at.bodies)));
        gradients.resize(points.len(), V3::zeros());
        let Some((length, velocity)) = polyline(points, gradients) else {
            *dt = None;
            return;
        };
        let state = muscle_parts(length, velocity, &self.constants).state(
            self.activation,
            &self.geometry,
            &self.material,
            &self.constants,
        );
        let w = inverse_mass(at.nodes, at.bodies, &self.path, points, gradients);
        *dt = Some(oscillator_dt(state.stiffness, state.damping_coefficient, w));
        self.length = length;
        self.velocity = velocity;
        self.state = state;
    }

    /// Adds the tension of the muscle evaluated into `path` to its points and
    /// limits the step, or names the muscle if its path's points coincide.
    fn add(
        &self,
        path: &MusclePath,
        at: &State,
        forces: &mut Forces,
        stable: &mut StableStep,
    ) -> Result<(), SimError> {
        let Some(dt) = path.dt else {
            return Err(SimError::Element {
                time: at.time,
                element: self.element,
                reason: "two consecutive points of the muscle path coincide".into(),
            });
        };
        // Force on point j is −F ∂l/∂x_j (the muscle pulls its points together).
        forces.apply_axial(
            at.bodies,
            &self.path,
            &path.points,
            &path.gradients,
            self.state.force - self.state.damping_force,
            self.state.damping_force,
        );
        let element = self.element;
        stable.limit(dt, || format!("elements[{element}] (muscle)"));
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::assembly::Nodes;
    use crate::fe::energy::Category;
    use crate::fe::test_models::{evaluate_term, free_nodes};
    use nalgebra::Vector2;

    /// A straight muscle from node 0 at the origin to node 1 at (l, 0, 0), the
    /// insertion moving at (u, 0, 0); pcsa 1e-4 m², l_opt 0.2 m.
    fn straight(activation: f64, l: f64, u: f64) -> (Muscle, Nodes) {
        let mut nodes = free_nodes(&[(V3::zeros(), 1.0), (V3::new(l, 0.0, 0.0), 1.0)]);
        nodes.v[1] = V3::new(u, 0.0, 0.0);
        let muscle = Muscle {
            element: 2,
            name: "m".into(),
            group: "flexor".into(),
            path: vec![PointRef::Node(0), PointRef::Node(1)],
            material: MuscleMaterial::table2_flexor(),
            geometry: MuscleGeometry {
                pcsa: 1e-4,
                l_opt: 0.2,
                c_sh: 0.5,
            },
            constants: LawConstants::new(
                &MuscleGeometry {
                    pcsa: 1e-4,
                    l_opt: 0.2,
                    c_sh: 0.5,
                },
                &MuscleMaterial::table2_flexor(),
            ),
            activation,
            length: 0.0,
            velocity: 0.0,
            state: MuscleState::default(),
            evaluated: MusclePath::default(),
        };
        (muscle, nodes)
    }

    /// Evaluates one muscle alone; returns it (with its state) and the forces.
    fn evaluate(muscle: Muscle, nodes: &Nodes) -> Result<(Muscle, Forces), SimError> {
        let mut muscles = [muscle];
        let (forces, _) = evaluate_term(nodes, &[], 0.0, |at, forces, stable| {
            add_muscle_forces(&mut muscles, at, forces, stable, &mut MusclePath::default())
        })?;
        let [muscle] = muscles;
        Ok((muscle, forces))
    }

    #[test]
    fn an_isometric_muscle_at_optimum_length_pulls_its_ends_together() {
        // At l = l_opt and V = 0: f_L = 1, f_V = 1, no passive or damping stress, so
        // F = N_a σ_max PCSA = 0.5 · 5e5 Pa · 1e-4 m² = 25 N, +x on the origin and
        // −x on the insertion, all of it internal.
        let (muscle, nodes) = straight(0.5, 0.2, 0.0);
        let (muscle, forces) = evaluate(muscle, &nodes).unwrap();
        let internal = &forces.nodal[Category::Internal as usize];
        assert!((internal[0] - V3::new(25.0, 0.0, 0.0)).norm() < 1e-12);
        assert!((internal[1] + V3::new(25.0, 0.0, 0.0)).norm() < 1e-12);
        assert_eq!(forces.nodal[Category::Damping as usize][0], V3::zeros());
        assert_eq!(muscle.length, 0.2);
        assert!((muscle.state.force - 25.0).abs() < 1e-12);
    }

    #[test]
    fn a_passive_lengthening_muscle_only_damps() {
        // N_a = 0 at l = l_opt: only the parallel damping D/l_opt · V · PCSA
        // = 4000/0.2 · 0.01 · 1e-4 = 0.02 N, booked as damping.
        let (muscle, nodes) = straight(0.0, 0.2, 0.01);
        let (muscle, forces) = evaluate(muscle, &nodes).unwrap();
        let [origin, insertion] = [0, 1].map(|k| forces.nodal[Category::Damping as usize][k]);
        assert!((origin.x - 0.02).abs() < 1e-15 && origin.yz() == Vector2::zeros());
        assert_eq!(insertion, -origin);
        let internal = &forces.nodal[Category::Internal as usize];
        assert!(internal.iter().all(|f| *f == V3::zeros()));
        assert_eq!(
            (muscle.velocity, muscle.state.damping_force),
            (0.01, muscle.state.force)
        );
    }

    #[test]
    fn a_muscle_whose_ends_coincide_names_its_model_element() {
        let (muscle, nodes) = straight(0.5, 0.0, 0.0);
        let err = evaluate(muscle, &nodes).unwrap_err();
        assert!(
            matches!(err, SimError::Element { element: 2, .. }),
            "{err:?}"
        );
    }

    #[test]
    fn many_muscles_give_the_same_bits_on_any_number_of_threads_and_name_the_first_bad_one() {
        // A chain of muscles past `PARALLEL_MIN_MUSCLES`, muscle i from node
        // i to node i + 1, the nodes moved and moving (seeded), the activations
        // varied. Independent value: one thread. Forces, muscle states and stable
        // step must be the same bits on three threads.
        let n = PARALLEL_MIN_MUSCLES + 100;
        let wave = |k: usize, s: f64| (s * (k as f64 + 1.0)).sin();
        let points: Vec<(V3, f64)> = (0..=n)
            .map(|k| {
                (
                    V3::new(0.2 * k as f64, 0.01 * wave(k, 1.3), 0.01 * wave(k, 0.7)),
                    1.0,
                )
            })
            .collect();
        let mut nodes = free_nodes(&points);
        for (k, v) in nodes.v.iter_mut().enumerate() {
            *v = V3::new(wave(k, 0.9), wave(k, 1.7), wave(k, 2.9)) * 0.05;
        }
        let (template, _) = straight(0.0, 0.2, 0.0);
        let muscles: Vec<Muscle> = (0..n)
            .map(|i| Muscle {
                element: 100 + i,
                path: vec![PointRef::Node(i), PointRef::Node(i + 1)],
                activation: 0.55 + 0.45 * wave(i, 0.31),
                ..template.clone()
            })
            .collect();
        let run = |nodes: &Nodes, threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut muscles = muscles.clone();
            let r = pool.install(|| {
                evaluate_term(nodes, &[], 0.0, |at, forces, stable| {
                    add_muscle_forces(&mut muscles, at, forces, stable, &mut MusclePath::default())
                })
            });
            (muscles, r)
        };
        let bits = |(muscles, r): &(Vec<Muscle>, Result<(Forces, StableStep), SimError>)| {
            let (forces, stable) = r.as_ref().unwrap();
            let mut b: Vec<u64> = forces
                .nodal
                .iter()
                .flatten()
                .flat_map(|f| f.iter().map(|c| c.to_bits()))
                .collect();
            b.push(stable.dt.to_bits());
            for m in muscles {
                let s = &m.state;
                b.extend(
                    [m.length, m.velocity, s.force, s.damping_force, s.stiffness].map(f64::to_bits),
                );
            }
            (b, stable.limiting.clone())
        };
        let one = run(&nodes, 1);
        assert_eq!(bits(&one), bits(&run(&nodes, 3)));
        assert!(one.0.iter().all(|m| m.state.force != 0.0));
        // Two paths collapsed: the error names the first in element order.
        for k in [n - 50, 60] {
            nodes.x[k + 1] = nodes.x[k];
        }
        for threads in [1, 3] {
            let err = run(&nodes, threads).1.unwrap_err();
            assert!(
                matches!(err, SimError::Element { element: 160, .. }),
                "{threads} threads: {err:?}"
            );
        }
    }
}
