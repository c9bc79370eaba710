//! The force terms in joint coordinates: every force of the model reduced to the
//! generalised force on the joint angle θ (a moment about the axis) and to forces on
//! the free point masses, per energy category, with the stable-step bound of the
//! coupled system.
//!
//! The same laws as the FE engine's terms (`forces/`): the Hill law and polyline of
//! `elements/muscle.rs`, the discrete law of `elements/spring.rs`, the joint spring
//! of `joints.rs`, the loads of `loads.rs`. Only the kinematics differ: a point on
//! the turning body is x(θ) = b + cos φ r + sin φ (n × r) (φ = θ − θ₀, r its
//! offset from the axis, b its foot on it), so ∂x/∂θ = n × (x − p) exactly and a
//! force f on it contributes n·((x − p) × f) = f·∂x/∂θ to the generalised force.

use nalgebra::Vector3;

use crate::fe::elements::muscle::{
    muscle_parts, polyline, LawConstants, MuscleGeometry, MuscleMaterial, MuscleParts, PathPoint,
};
use crate::fe::elements::spring::Discrete;
use crate::fe::energy::{Category, CATEGORIES};
use crate::fe::error::SimError;
use crate::fe::joints::{oscillator_dt, SpringLaw};
use crate::fe::loads;
use crate::fe::model::Load;

use super::rigid_paths::RigidPaths;

type V3 = Vector3<f64>;

/// A point of the model in joint coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Anchor {
    /// On a fixed body, or a fixed node: it never moves.
    Fixed(V3),
    /// On the turning body.
    Turning(TurningPoint),
    /// A free point mass: index into [`FreeMasses`].
    Free(usize),
}

/// A point on the turning body: x(φ) = foot + cos φ · radial + sin φ · tangent.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct TurningPoint {
    pub foot: V3,
    pub radial: V3,
    pub tangent: V3,
}

impl TurningPoint {
    /// The point at `x0` when φ = 0, on the axis through `point` along unit `axis`.
    pub(crate) fn new(x0: &V3, point: &V3, axis: &V3) -> TurningPoint {
        let foot = point + axis * axis.dot(&(x0 - point));
        let radial = x0 - foot;
        TurningPoint {
            foot,
            radial,
            tangent: axis.cross(&radial),
        }
    }

    /// Position and ∂x/∂θ at (cos φ, sin φ).
    #[inline]
    fn at(&self, c: f64, s: f64) -> (V3, V3) {
        (
            self.foot + self.radial * c + self.tangent * s,
            self.tangent * c - self.radial * s,
        )
    }
}

/// The free point masses (the handle of a rig): positions x_n, velocities v_{n−½},
/// the last acceleration a_{n−1}, and the velocity the forces at t_n see,
/// v_{n−½} + ½Δt_{n−½} a_{n−1} (see the module doc).
#[derive(Clone, Debug, Default)]
pub(crate) struct FreeMasses {
    /// Model node index of each.
    pub node: Vec<usize>,
    pub mass: Vec<f64>,
    pub x: Vec<V3>,
    pub v: Vec<V3>,
    pub a: Vec<V3>,
    pub v_at: Vec<V3>,
}

/// A muscle in joint coordinates.
#[derive(Clone, Debug)]
pub(crate) struct ReducedMuscle {
    pub element: usize,
    /// Index of its material among the model's muscle materials.
    pub group: usize,
    pub path: Vec<Anchor>,
    /// When no point of its path is a free mass (the arm's muscles): its index
    /// among the [`RigidPaths`], which evaluate its length, ∂l/∂θ and law parts.
    pub rigid_path: Option<usize>,
    pub geometry: MuscleGeometry,
    pub material: MuscleMaterial,
    pub constants: LawConstants,
    pub activation: f64,
    /// The activation over the last step taken.
    pub activation_before: f64,
    /// At the last evaluation: the law's activation-free parts, ∂l/∂θ, the
    /// generalised inverse mass and ∂l/∂x of the free masses on the path.
    pub parts: MuscleParts,
    pub dl_dtheta: f64,
    pub inverse_mass: f64,
    pub free_gradients: Vec<(usize, V3)>,
}

/// A discrete spring / damper in joint coordinates.
#[derive(Clone, Debug)]
pub(crate) struct ReducedDiscrete {
    pub element: usize,
    pub ends: [Anchor; 2],
    pub law: Discrete,
    /// Axial force at the last evaluation [N] (tension > 0).
    pub force: f64,
}

/// The revolute joint's own spring and damper.
#[derive(Clone, Debug)]
pub(crate) struct ReducedJoint {
    pub spring: SpringLaw,
    pub damping: f64,
}

/// What the turning body carries besides its elements: its inertia about the axis,
/// its mass and centre (for gravity), the loads.
#[derive(Clone, Debug)]
pub(crate) struct TurningBody {
    pub inertia: f64,
    pub inverse_inertia: f64,
    pub mass: f64,
    pub center: TurningPoint,
}

/// What every term but the muscles gives at one state (they depend on no
/// activation), in the form of [`Evaluation`]'s sums.
#[derive(Clone, Debug, Default)]
pub(crate) struct Passive {
    moment: [f64; CATEGORIES],
    free: Vec<[V3; CATEGORIES]>,
    kw: f64,
    cw: f64,
    largest: (f64, &'static str),
    /// M(θ) and c·θ̇ of the joint (resisting moments).
    pub spring_moment: f64,
    pub damping_moment: f64,
}

/// The forces at one state, per energy category: the generalised force on θ and
/// the force on each free mass; and the stable step.
#[derive(Clone, Debug, Default)]
pub(crate) struct Evaluation {
    pub moment: [f64; CATEGORIES],
    pub free: Vec<[V3; CATEGORIES]>,
    /// Stable step of the whole system [s] and what bounds it most.
    pub stable_dt: f64,
    pub limiting: &'static str,
}

/// The state the forces are evaluated at.
pub(crate) struct At<'a> {
    pub time: f64,
    /// θ − θ₀ and θ̇ (at t_n, extrapolated from the last half step).
    pub phi: f64,
    pub theta: f64,
    pub rate: f64,
    pub free: &'a FreeMasses,
}

/// Scratch buffers reused by every evaluation.
#[derive(Clone, Debug, Default)]
pub(crate) struct Scratch {
    points: Vec<PathPoint>,
    gradients: Vec<V3>,
    turning: Vec<V3>,
}

/// Everything the terms act on.
pub(crate) struct Terms<'a> {
    pub body: &'a TurningBody,
    pub joint: &'a ReducedJoint,
    pub muscles: &'a mut [ReducedMuscle],
    pub rigid_paths: &'a mut RigidPaths,
    pub discretes: &'a mut [ReducedDiscrete],
    pub loads: &'a [Load],
    /// Free masses' indices of the model's nodes (None: not a free mass), and the
    /// anchors of the nodes loads act on.
    pub node_anchor: &'a [Option<Anchor>],
}

/// Resolves an anchor: position, velocity and ∂x/∂θ (zero off the turning body).
#[inline]
fn resolve(a: &Anchor, c: f64, s: f64, at: &At) -> (PathPoint, V3) {
    match a {
        Anchor::Fixed(x) => (
            PathPoint {
                position: *x,
                velocity: V3::zeros(),
            },
            V3::zeros(),
        ),
        Anchor::Turning(p) => {
            let (x, dx) = p.at(c, s);
            (
                PathPoint {
                    position: x,
                    velocity: dx * at.rate,
                },
                dx,
            )
        }
        Anchor::Free(i) => (
            PathPoint {
                position: at.free.x[*i],
                velocity: at.free.v_at[*i],
            },
            V3::zeros(),
        ),
    }
}

/// A muscle path's two consecutive points in one place.
fn coincide(time: f64, element: usize) -> SimError {
    SimError::Element {
        time,
        element,
        reason: "two consecutive points of the muscle path coincide".into(),
    }
}

/// The generalised inverse mass of a gradient: (∂l/∂θ)²/I + Σ |∂l/∂x_i|²/m_i.
fn inverse_mass(
    dl_dtheta: f64,
    path: &[Anchor],
    gradients: &[V3],
    body: &TurningBody,
    free: &FreeMasses,
) -> f64 {
    let mut w = dl_dtheta * dl_dtheta * body.inverse_inertia;
    for (a, g) in path.iter().zip(gradients) {
        if let Anchor::Free(i) = a {
            w += g.norm_squared() / free.mass[*i];
        }
    }
    w
}

/// Evaluates every term at `at`: the muscles' kinematics and activation-free law
/// into the muscles, everything else into `passive`. [`assemble`] then sums them.
pub(crate) fn evaluate(
    terms: &mut Terms,
    at: &At,
    passive: &mut Passive,
    scratch: &mut Scratch,
) -> Result<(), SimError> {
    let (s, c) = at.phi.sin_cos();
    passive.moment = [0.0; CATEGORIES];
    passive.free.clear();
    passive
        .free
        .resize(at.free.node.len(), [V3::zeros(); CATEGORIES]);
    let (internal, damping, external) = (
        Category::Internal as usize,
        Category::Damping as usize,
        Category::External as usize,
    );
    let body = terms.body;
    let out = passive;

    // The joint's spring and damper: −M(θ) − c θ̇ on θ.
    let spring_moment = terms.joint.spring.moment(at.theta);
    let damping_moment = terms.joint.damping * at.rate;
    out.moment[internal] -= spring_moment;
    out.moment[damping] -= damping_moment;
    out.spring_moment = spring_moment;
    out.damping_moment = damping_moment;
    // Σ k·w and Σ c·w, and the largest k·w (what sets the step, named).
    let k_joint = terms.joint.spring.max_stiffness() / body.inertia;
    out.kw = k_joint;
    out.cw = terms.joint.damping / body.inertia;
    out.largest = (k_joint, "the joint spring");

    let Scratch {
        points,
        gradients,
        turning,
    } = scratch;
    terms
        .rigid_paths
        .evaluate(c, s, at.rate)
        .map_err(|element| coincide(at.time, element))?;
    let rigid = &*terms.rigid_paths;
    for m in terms.muscles.iter_mut() {
        if let Some(p) = m.rigid_path {
            m.parts = rigid.parts(p);
            let dl_dtheta = rigid.dl_dtheta(p);
            m.dl_dtheta = dl_dtheta;
            m.inverse_mass = dl_dtheta * dl_dtheta * body.inverse_inertia;
            continue;
        }
        points.clear();
        turning.clear();
        for a in &m.path {
            let (p, dx) = resolve(a, c, s, at);
            points.push(p);
            turning.push(dx);
        }
        gradients.resize(points.len(), V3::zeros());
        let Some((length, velocity)) = polyline(points, gradients) else {
            return Err(coincide(at.time, m.element));
        };
        m.parts = muscle_parts(length, velocity, &m.constants);
        m.dl_dtheta = gradients
            .iter()
            .zip(turning.iter())
            .map(|(g, d)| g.dot(d))
            .sum();
        m.inverse_mass = inverse_mass(m.dl_dtheta, &m.path, gradients, body, at.free);
        m.free_gradients.clear();
        for (a, g) in m.path.iter().zip(gradients.iter()) {
            if let Anchor::Free(i) = a {
                m.free_gradients.push((*i, *g));
            }
        }
    }

    for d in terms.discretes.iter_mut() {
        points.clear();
        turning.clear();
        for a in &d.ends {
            let (p, dx) = resolve(a, c, s, at);
            points.push(p);
            turning.push(dx);
        }
        gradients.resize(2, V3::zeros());
        let Some((length, rate)) = polyline(points, gradients) else {
            return Err(SimError::Element {
                time: at.time,
                element: d.element,
                reason: "the two ends of the spring coincide".into(),
            });
        };
        let r = d.law.response(length, rate);
        let dl_dtheta = gradients[0].dot(&turning[0]) + gradients[1].dot(&turning[1]);
        out.moment[internal] -= r.elastic_force * dl_dtheta;
        out.moment[damping] -= r.damping_force * dl_dtheta;
        for (a, g) in d.ends.iter().zip(gradients.iter()) {
            if let Anchor::Free(i) = a {
                out.free[*i][internal] -= g * r.elastic_force;
                out.free[*i][damping] -= g * r.damping_force;
            }
        }
        let w = inverse_mass(dl_dtheta, &d.ends, gradients, body, at.free);
        out.kw += r.stiffness * w;
        out.cw += r.damping_coefficient * w;
        if r.stiffness * w > out.largest.0 {
            out.largest = (r.stiffness * w, "a spring");
        }
        d.force = r.elastic_force + r.damping_force;
    }

    // Loads, all external: gravity on the body and the free masses, then each load.
    let g = loads::gravity(terms.loads, at.time);
    if g != V3::zeros() {
        out.moment[external] += (g * body.mass).dot(&body.center.at(c, s).1);
        for (i, m) in at.free.mass.iter().enumerate() {
            out.free[i][external] += g * *m;
        }
    }
    for load in terms.loads {
        if let Load::NodeForce { node, force, curve } = load {
            let f = force * loads::scale(curve, at.time);
            match terms.node_anchor.get(*node).copied().flatten() {
                Some(Anchor::Turning(p)) => out.moment[external] += f.dot(&p.at(c, s).1),
                Some(Anchor::Free(i)) => out.free[i][external] += f,
                _ => {}
            }
        }
    }
    Ok(())
}

/// Sums the terms of the last [`evaluate`] with the muscles at their activations
/// into `out`: the muscles' responses, the generalised forces and the stable step.
///
/// The stable step bounds the coupled system: all terms act on the same few
/// coordinates, so their k·w and c·w are summed (the trace of M⁻¹K bounds its
/// largest eigenvalue) before the damped-oscillator formula of `joints.rs`.
pub(crate) fn assemble(muscles: &[ReducedMuscle], passive: &Passive, out: &mut Evaluation) {
    out.moment = passive.moment;
    out.free.clone_from(&passive.free);
    let (mut kw, mut cw, mut largest) = (passive.kw, passive.cw, passive.largest);
    for m in muscles {
        let state = m
            .parts
            .state(m.activation, &m.geometry, &m.material, &m.constants);
        add_muscle_force(out, m, state.force, state.damping_force);
        kw += state.stiffness * m.inverse_mass;
        cw += state.damping_coefficient * m.inverse_mass;
        if state.stiffness * m.inverse_mass > largest.0 {
            largest = (state.stiffness * m.inverse_mass, "a muscle");
        }
    }
    out.stable_dt = oscillator_dt(kw, cw, 1.0);
    out.limiting = largest.1;
}

/// The generalised forces of the last [`evaluate`] with the muscles at the
/// activations of the step before (`activation_before`): forces only, no stable
/// step, the muscles' states untouched.
pub(crate) fn assemble_before(muscles: &[ReducedMuscle], passive: &Passive, out: &mut Evaluation) {
    out.moment = passive.moment;
    out.free.clone_from(&passive.free);
    for m in muscles {
        let (force, damping_force) = m
            .parts
            .forces(m.activation_before, &m.geometry, &m.material);
        add_muscle_force(out, m, force, damping_force);
    }
}

/// Adds a muscle's tension `force` (of which `damping_force` viscous) to the
/// generalised forces: it shortens the path, −F ∂l/∂q on every coordinate q.
fn add_muscle_force(out: &mut Evaluation, m: &ReducedMuscle, force: f64, damping_force: f64) {
    let (internal, damping) = (Category::Internal as usize, Category::Damping as usize);
    let elastic = force - damping_force;
    out.moment[internal] -= elastic * m.dl_dtheta;
    out.moment[damping] -= damping_force * m.dl_dtheta;
    for (i, g) in &m.free_gradients {
        out.free[*i][internal] -= g * elastic;
        out.free[*i][damping] -= g * damping_force;
    }
}
