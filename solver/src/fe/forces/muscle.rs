//! Muscles at run time: the Hill-type law (`elements/muscle.rs`) along each
//! muscle's polyline path, its tension on the path points, and its stable step.

use nalgebra::Vector3;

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
}

/// Adds every muscle's tension to its path points (split into the contractile and
/// parallel-elastic part, internal, and the parallel damping, damping) and limits
/// the stable step. `points` and `gradients` are reused buffers.
pub(crate) fn add_muscle_forces(
    muscles: &mut [Muscle],
    at: &State,
    forces: &mut Forces,
    stable: &mut StableStep,
    points: &mut Vec<PathPoint>,
    gradients: &mut Vec<V3>,
) -> Result<(), SimError> {
    for m in muscles.iter_mut() {
        points.clear();
        points.extend(m.path.iter().map(|p| p.state(at.nodes, at.bodies)));
        gradients.resize(points.len(), V3::zeros());
        let Some((length, velocity)) = polyline(points, gradients) else {
            return Err(SimError::Element {
                time: at.time,
                element: m.element,
                reason: "two consecutive points of the muscle path coincide".into(),
            });
        };
        let state = muscle_parts(length, velocity, &m.constants).state(
            m.activation,
            &m.geometry,
            &m.material,
            &m.constants,
        );
        // Force on point j is −F ∂l/∂x_j (the muscle pulls its points together).
        forces.apply_axial(
            at.bodies,
            &m.path,
            points,
            gradients,
            state.force - state.damping_force,
            state.damping_force,
        );
        let w = inverse_mass(at.nodes, at.bodies, &m.path, points, gradients);
        let dt = oscillator_dt(state.stiffness, state.damping_coefficient, w);
        let element = m.element;
        m.length = length;
        m.velocity = velocity;
        m.state = state;
        stable.limit(dt, || format!("elements[{element}] (muscle)"));
    }
    Ok(())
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
        };
        (muscle, nodes)
    }

    /// Evaluates one muscle alone; returns it (with its state) and the forces.
    fn evaluate(muscle: Muscle, nodes: &Nodes) -> Result<(Muscle, Forces), SimError> {
        let mut muscles = [muscle];
        let (forces, _) = evaluate_term(nodes, &[], 0.0, |at, forces, stable| {
            add_muscle_forces(
                &mut muscles,
                at,
                forces,
                stable,
                &mut Vec::new(),
                &mut Vec::new(),
            )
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
}
