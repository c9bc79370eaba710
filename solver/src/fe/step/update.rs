//! Phases 3–5 of the step: the central-difference update and the energy account.
//!
//! v_{n+½} = v_{n−½} + Δt_n f_n/m for free nodes, Δt_n = ½(Δt_{n−½} + Δt_{n+½});
//! forces on slaved nodes are gathered into their body's force and moment about its
//! centre, and bodies update their momenta (`rigid.rs`); the work of every category
//! and the whole-step kinetic energy at t_n close the energy account (`energy.rs`);
//! then x_{n+1} = x_n + Δt_{n+½} v_{n+½}, bodies move and place their slaved nodes.

use nalgebra::Vector3;
use rayon::prelude::*;

use crate::fe::assembly::Nodes;
use crate::fe::energy::{Category, Energy, ALL_CATEGORIES, CATEGORIES};
use crate::fe::forces::Forces;
use crate::fe::rigid::{Body, Wrench};

type V3 = Vector3<f64>;

/// Nodes per task of the nodal update. The energy sums are taken per chunk of this
/// many nodes and the chunks' sums added in order, so they are the same bits on any
/// number of threads (and, for a model of at most this many nodes, those of one
/// sum over all nodes).
pub(crate) const NODE_CHUNK: usize = 1024;

/// Below this many nodes the nodal update (and the other loops over all nodes:
/// clearing the forces, the finiteness check) runs on the calling thread: the
/// work per node (a few dozen operations) does not pay for waking the thread pool.
pub(crate) const PARALLEL_MIN_NODES: usize = 4096;

/// One chunk's share of the energy account.
#[derive(Clone, Copy, Default)]
struct ChunkEnergy {
    before: [f64; CATEGORIES],
    after: [f64; CATEGORIES],
    kinetic: f64,
    jump: f64,
}

/// Whole-step value at t_n from the half-step values around it (`before` at
/// t_n − Δt_{n−½}/2, `after` at t_n + Δt/2), linearly interpolated; the first step
/// (no step before) takes `before`, the initial value.
fn whole_step(before: V3, after: V3, dt_before: f64, dt: f64) -> V3 {
    if dt_before == 0.0 {
        before
    } else {
        (before * dt + after * dt_before) / (dt_before + dt)
    }
}

/// The weight product αβ of the velocity-jump energy (`energy.rs`).
fn jump_weight(dt_before: f64, dt: f64) -> f64 {
    if dt_before == 0.0 {
        // First step: the jump is to the virtual v_{−½} = 2v₀ − v_{½} (energy.rs).
        return 1.0;
    }
    let s = dt_before + dt;
    dt_before * dt / (s * s)
}

/// Velocities from v_{n−½} to v_{n+½} with the forces f_n at `time` = t_n, the last
/// step `dt_before` = Δt_{n−½} (0 before the first) and the new one `dt`; closes the
/// energy account at t_n.
pub(crate) fn update_velocities(
    dt: f64,
    dt_before: f64,
    time: f64,
    nodes: &mut Nodes,
    forces: &Forces,
    bodies: &mut [Body],
    energy: &mut Energy,
) {
    let dt_vel = 0.5 * (dt_before + dt);
    let mut before = [0.0; CATEGORIES];
    let mut after = [0.0; CATEGORIES];
    let mut kinetic = 0.0;
    let mut jump = 0.0;
    let jump_weight = jump_weight(dt_before, dt);
    {
        let Nodes {
            v,
            mass,
            integrated,
            ..
        } = &mut *nodes;
        let (mass, integrated) = (&mass[..], &integrated[..]);
        let chunk = |(c, v): (usize, &mut [V3])| {
            // The chunk's slices of every array, of one length: indexing them
            // needs no bounds checks.
            let nodes = c * NODE_CHUNK..c * NODE_CHUNK + v.len();
            let f: [&[V3]; CATEGORIES] =
                std::array::from_fn(|cat| &forces.nodal[cat][nodes.clone()]);
            let (mass, integrated) = (&mass[nodes.clone()], &integrated[nodes]);
            let mut e = ChunkEnergy::default();
            for (o, v) in v.iter_mut().enumerate() {
                if !integrated[o] {
                    continue;
                }
                let total: V3 = (0..CATEGORIES).map(|c| f[c][o]).sum();
                let v_before = *v;
                let v_after = v_before + total * (dt_vel / mass[o]);
                for c in 0..CATEGORIES {
                    let f = f[c][o];
                    e.before[c] += f.dot(&v_before) * dt_before;
                    e.after[c] += f.dot(&v_after) * dt;
                }
                let v_whole = whole_step(v_before, v_after, dt_before, dt);
                e.kinetic += 0.5 * mass[o] * v_whole.norm_squared();
                e.jump += 0.5 * mass[o] * jump_weight * (v_after - v_before).norm_squared();
                *v = v_after;
            }
            e
        };
        let chunks: Vec<ChunkEnergy> = if v.len() >= PARALLEL_MIN_NODES {
            v.par_chunks_mut(NODE_CHUNK)
                .enumerate()
                .map(chunk)
                .collect()
        } else {
            v.chunks_mut(NODE_CHUNK).enumerate().map(chunk).collect()
        };
        for e in &chunks {
            for c in 0..CATEGORIES {
                before[c] += e.before[c];
                after[c] += e.after[c];
            }
            kinetic += e.kinetic;
            jump += e.jump;
        }
    }
    for (b, body) in bodies.iter_mut().enumerate() {
        // Gather: direct body wrenches plus the slaved nodes' forces, per category.
        let mut wrenches = forces.body[b];
        let center = body.center;
        for &k in &body.nodes {
            for (c, w) in wrenches.iter_mut().enumerate() {
                let f = forces.nodal[c][k];
                w.force += f;
                w.moment += (nodes.x[k] - center).cross(&f);
            }
        }
        let mut total = Wrench::default();
        wrenches.iter().for_each(|w| total.add(w));
        let (v_before, w_before, l_before) =
            (body.velocity, body.angular_velocity, body.angular_momentum);
        body.update_velocity(&total, dt_vel, dt, time);
        let (v_after, w_after, l_after) =
            (body.velocity, body.angular_velocity, body.angular_momentum);
        let reaction = body.reaction;
        let power = |w: &Wrench, v: &V3, omega: &V3| w.force.dot(v) + w.moment.dot(omega);
        for c in 0..CATEGORIES {
            before[c] += power(&wrenches[c], &v_before, &w_before) * dt_before;
            after[c] += power(&wrenches[c], &v_after, &w_after) * dt;
        }
        // The constraint's work is external work (a prescribed motion drives the model).
        before[Category::External as usize] += power(&reaction, &v_before, &w_before) * dt_before;
        after[Category::External as usize] += power(&reaction, &v_after, &w_after) * dt;
        let v_whole = whole_step(v_before, v_after, dt_before, dt);
        let w_whole = if body.is_free() {
            body.angular_velocity_of(&whole_step(l_before, l_after, dt_before, dt))
        } else {
            whole_step(w_before, w_after, dt_before, dt)
        };
        kinetic += body.kinetic_energy(&v_whole, &w_whole);
        jump += jump_weight * body.kinetic_energy(&(v_after - v_before), &(w_after - w_before));
    }
    for (c, cat) in ALL_CATEGORIES.into_iter().enumerate() {
        energy.add_work(cat, before[c], after[c]);
    }
    // The viscous solids' dissipation over the step that ended at t_n (skipped when
    // zero so that models without one keep their exact energy sums).
    if forces.solid_dissipation != 0.0 {
        energy.dissipate(forces.solid_dissipation);
    }
    energy.close(time, kinetic, jump);
}

/// Positions from x_n to x_{n+1} = x_n + Δt v_{n+½} for free nodes; bodies move to
/// t_n + Δt and place their slaved nodes (x_i = c + R r_i, v_i = v_c + ω × (x_i − c)).
pub(crate) fn update_positions(dt: f64, time: f64, nodes: &mut Nodes, bodies: &mut [Body]) {
    let one = |((x, v), integrated): ((&mut V3, &V3), &bool)| {
        if *integrated {
            *x += v * dt;
        }
    };
    if nodes.x.len() >= PARALLEL_MIN_NODES {
        nodes
            .x
            .par_iter_mut()
            .zip(nodes.v.par_iter())
            .zip(nodes.integrated.par_iter())
            .with_min_len(NODE_CHUNK)
            .for_each(one);
    } else {
        nodes
            .x
            .iter_mut()
            .zip(nodes.v.iter())
            .zip(nodes.integrated.iter())
            .for_each(one);
    }
    let t_next = time + dt;
    for body in bodies.iter_mut() {
        body.update_position(dt, t_next);
        for (i, &k) in body.nodes.iter().enumerate() {
            nodes.x[k] = body.point(&body.offsets[i]);
            nodes.v[k] = body.point_velocity(&nodes.x[k]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::test_models::{free_body, free_nodes};

    /// One node of mass `m` at rest at the origin with force `f` (internal) on it.
    fn pushed_node(m: f64, f: V3) -> (Nodes, Forces) {
        let nodes = free_nodes(&[(V3::zeros(), m)]);
        let mut forces = Forces::new(1, 0);
        forces.nodal[Category::Internal as usize][0] = f;
        (nodes, forces)
    }

    #[test]
    fn the_first_step_starts_from_the_half_step_velocity() {
        // From rest, f = 2 N on 4 kg, Δt = 0.1 s: v_{½} = v₀ + ½Δt f/m = 0.025 m/s and
        // x₁ = x₀ + Δt v_{½} = 0.0025 m.
        let (mut nodes, forces) = pushed_node(4.0, V3::new(2.0, 0.0, 0.0));
        let mut energy = Energy::default();
        update_velocities(0.1, 0.0, 0.0, &mut nodes, &forces, &mut [], &mut energy);
        assert!((nodes.v[0].x - 0.025).abs() < 1e-17);
        update_positions(0.1, 0.0, &mut nodes, &mut []);
        assert!((nodes.x[0].x - 0.0025).abs() < 1e-18);
    }

    #[test]
    fn a_steady_step_adds_dt_f_over_m() {
        // Constant Δt = 0.1 s after the first step: v_{n+½} = v_{n−½} + Δt f/m =
        // 1 + 0.1 · 2/4 = 1.05 m/s. The whole-step velocity is the mean of the two,
        // 1.025 m/s, so the kinetic energy at t_n is ½ · 4 · 1.025² = 2.10125 J.
        let (mut nodes, forces) = pushed_node(4.0, V3::new(2.0, 0.0, 0.0));
        nodes.v[0] = V3::new(1.0, 0.0, 0.0);
        let mut energy = Energy::default();
        update_velocities(0.1, 0.1, 0.3, &mut nodes, &forces, &mut [], &mut energy);
        assert!((nodes.v[0].x - 1.05).abs() < 1e-15);
        assert!((energy.current.kinetic - 2.10125).abs() < 1e-12);
        assert_eq!(energy.current.time, 0.3);
    }

    #[test]
    fn the_whole_step_value_interpolates_between_the_half_steps() {
        // v_{n−½} = 1 at t_n − ½, v_{n+½} = 3 at t_n + 3/2 (Δt before 1, after 3):
        // at t_n the line through them gives 1 + (3 − 1) · ½/2 = 1.5.
        let v = whole_step(V3::x(), V3::x() * 3.0, 1.0, 3.0);
        assert_eq!(v, V3::x() * 1.5);
        // Constant steps weigh the whole step ½ and ½: αβ = Δt²/(2Δt)² = ¼; the first
        // step takes the whole jump to the virtual v_{−½}.
        assert_eq!(jump_weight(0.1, 0.1), 0.25);
        assert_eq!(jump_weight(0.0, 0.1), 1.0);
    }

    #[test]
    fn a_slaved_node_follows_its_body() {
        // A body at the origin moving at (1, 0, 0) m/s carries a node at (0, 2, 0):
        // after Δt = 0.5 s the node is at (0.5, 2, 0) and moves with the body.
        let mut nodes = free_nodes(&[(V3::new(0.0, 2.0, 0.0), 0.0)]);
        nodes.owner[0] = Some(0);
        let mut body = free_body(V3::zeros(), 1.0, 1.0);
        body.velocity = V3::x();
        body.nodes = vec![0];
        body.offsets = vec![V3::new(0.0, 2.0, 0.0)];
        let mut bodies = [body];
        update_positions(0.5, 0.0, &mut nodes, &mut bodies);
        assert_eq!(nodes.x[0], V3::new(0.5, 2.0, 0.0));
        assert_eq!(nodes.v[0], V3::x());
    }
}
