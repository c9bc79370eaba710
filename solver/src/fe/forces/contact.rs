//! Penalty contact forces (docs/fe-engine.md §12): for every secondary node, the
//! nearest facet of the main surface (bucket search, `contact/search.rs`); where
//! the node is inside the contact surface (the facets offset by the thickness) by
//! p > 0, a normal force k p (the `Contact` energy category), optional normal
//! damping ζ of the pair's critical value, and optional regularised Coulomb
//! friction (both `Damping`) on the node, and their opposite on the facet's
//! corners by the closest point's weights. Every pair within the search reach
//! bounds the stable step: Δt = 2/ω (√(1 + ζ²) − ζ), ω² = k gᵀM⁻¹g, and friction
//! (a damper of μ k p / v_ε below the regularisation speed v_ε) by 2/(c gᵀM⁻¹g);
//! a pair on a free node adds the elements' ω_e² = (2/Δt_e)² (the node vibrates on
//! both); the pairs on one rigid body together by ω² = Σ k_i w_i (its parallel
//! springs).
//!
//! Nodes are evaluated in parallel when there are many, then applied in node
//! order: the same bits on any number of threads.

use nalgebra::Vector3;
use rayon::prelude::*;

use crate::fe::assembly::Nodes;
use crate::fe::contact::geometry::{project, Projection};
use crate::fe::contact::search::Buckets;
use crate::fe::contact::surface::{Facet, SurfaceSet};
use crate::fe::contact::{ContactReport, ContactState, Hit, Pass};
use crate::fe::elements::muscle::PathPoint;
use crate::fe::energy::Category;
use crate::fe::error::SimError;
use crate::fe::forces::{Forces, PointRef, State};
use crate::fe::rigid::Body;
use crate::fe::step::{inverse_mass, StableStep};

type V3 = Vector3<f64>;

/// Below this many secondary nodes a pass runs on the calling thread.
const PARALLEL_MIN_NODES: usize = 512;

/// Below this distance from its closest point [m] a node takes the facet's normal
/// (the direction from the point is round-off there).
const CONTACT_NORMAL_MIN_DISTANCE: f64 = 1e-9;

/// Adds every contact's forces; a penetration past a contact's bound stops the run.
pub(crate) fn add_contact_forces(
    contacts: &mut [ContactState],
    surfaces: &[SurfaceSet],
    at: &State,
    forces: &mut Forces,
    stable: &mut StableStep,
    body_modes: &mut Vec<(f64, f64)>,
) -> Result<(), SimError> {
    // Per rigid body: Σ k_i w_i of the pairs within reach on it, and their largest
    // damping ratio. A body held by many pairs (a bone on its cartilage) vibrates
    // on all of them at once: ω² ≤ trace(M⁻¹K) = Σ k_i w_i, a bound the single
    // pairs' steps do not see.
    body_modes.clear();
    body_modes.resize(at.bodies.len(), (0.0, 0.0));
    // The elements' fastest mode so far (the force terms before contact have
    // reported theirs): a free node in contact vibrates on its elements and its
    // penalty at once, ω² ≤ ω_e² + k gᵀM⁻¹g, which the pair's step must take in.
    let element_omega2 = if stable.dt.is_finite() && stable.dt > 0.0 {
        (2.0 / stable.dt).powi(2)
    } else {
        0.0
    };
    for contact in contacts.iter_mut() {
        let mut report = ContactReport::default();
        let rules = Rules::of(contact, element_omega2);
        for (p, pass) in contact.passes.iter_mut().enumerate() {
            let main = &surfaces[pass.main];
            evaluate_pass(pass, main, &rules, at);
            for hit in pass.hits.iter().flatten() {
                for &(b, w) in hit.on_bodies.iter().filter(|e| e.0 != usize::MAX) {
                    let mode = &mut body_modes[b];
                    mode.0 += hit.stiffness * w;
                    mode.1 = mode.1.max(contact.damping_ratio);
                }
                stable.limit(hit.dt, || {
                    format!(
                        "contact {}: node {} on surface {}",
                        contact.name, hit.node, main.name
                    )
                });
                if hit.penetration <= 0.0 {
                    continue;
                }
                if hit.penetration > contact.bound {
                    return Err(SimError::Penetration {
                        time: at.time,
                        contact: contact.name.clone(),
                        node: hit.node,
                        surface: main.name.clone(),
                        facet: hit.facet,
                        depth: hit.penetration,
                        bound: contact.bound,
                    });
                }
                apply(forces, at.bodies, &main.facets[hit.facet], hit);
                let total = hit.elastic + hit.viscous;
                report.normal_force += total.dot(&hit.normal);
                // The first side is the nodes in the first pass, the facets in the second.
                report.force += if p == 0 { total } else { -total };
                report.friction_force += hit.friction;
                report.active += 1;
                report.max_penetration = report.max_penetration.max(hit.penetration);
                report.energy += 0.5 * hit.stiffness * hit.penetration * hit.penetration;
            }
        }
        contact.report = report;
    }
    for (b, &(kw, zeta)) in body_modes.iter().enumerate() {
        if kw > 0.0 {
            let dt = 2.0 / kw.sqrt() * ((1.0 + zeta * zeta).sqrt() - zeta);
            stable.limit(dt, || {
                format!("contacts on rigid body {b} (their pairs together)")
            });
        }
    }
    Ok(())
}

/// What a pass needs of its contact.
struct Rules {
    segment_scale: Option<f64>,
    thickness: f64,
    reach: f64,
    /// How far the main facets may move before the buckets are rebuilt.
    skin: f64,
    /// (2/Δt)² of the elements' stable step, for pairs on free nodes.
    element_omega2: f64,
    friction: f64,
    friction_velocity: f64,
    damping_ratio: f64,
}

impl Rules {
    fn of(c: &ContactState, element_omega2: f64) -> Rules {
        Rules {
            segment_scale: c.segment_scale,
            thickness: c.thickness,
            reach: c.reach(),
            skin: 0.25 * c.bound,
            element_omega2,
            friction: c.friction,
            friction_velocity: c.friction_velocity,
            damping_ratio: c.damping_ratio,
        }
    }
}

/// Rebuilds the pass's buckets at the current positions and finds each node's pair.
fn evaluate_pass(pass: &mut Pass, main: &SurfaceSet, rules: &Rules, at: &State) {
    let x = &at.nodes.x;
    pass.spheres.clear();
    pass.spheres.extend(main.facets.iter().map(|f| {
        let c = f.nodes().iter().map(|&n| x[n]).sum::<V3>() / f.corners as f64;
        let r = f
            .nodes()
            .iter()
            .map(|&n| (x[n] - c).norm_squared())
            .fold(0.0, f64::max)
            .sqrt();
        (c, r)
    }));
    // The buckets hold each facet's box grown by the reach and a skin: they stay
    // valid until a facet node has moved by the skin, so a fixed or slowly moving
    // surface is bucketed once in many steps (a rigid one once).
    let skin = rules.skin;
    let moved = pass.built_at.len() != main.nodes.len()
        || main
            .nodes
            .iter()
            .zip(&pass.built_at)
            .any(|(&n, x0)| (x[n] - x0).norm_squared() > skin * skin);
    if moved {
        pass.buckets.build(
            main.facets.iter().map(|f| {
                let mut lo = V3::repeat(f64::INFINITY);
                let mut hi = V3::repeat(f64::NEG_INFINITY);
                for &n in f.nodes() {
                    lo = lo.inf(&x[n]);
                    hi = hi.sup(&x[n]);
                }
                (lo, hi)
            }),
            rules.reach + skin,
        );
        pass.built_at.clear();
        pass.built_at.extend(main.nodes.iter().map(|&n| x[n]));
    }
    let Pass {
        nodes,
        node_stiffness,
        buckets,
        hits,
        spheres,
        ..
    } = pass;
    let near = Near { buckets, spheres };
    // Each node starts from the facet it had at the last evaluation: it is nearly
    // always the nearest again, and then every other candidate is skipped by its
    // sphere. (Ties between facets exactly as near keep the earlier one found, so
    // the result depends on the previous state only through such ties.)
    let one = |i: usize, previous: Option<usize>| {
        node_hit(
            nodes[i],
            node_stiffness[i],
            previous,
            main,
            &near,
            rules,
            at.nodes,
            at.bodies,
        )
    };
    if nodes.len() >= PARALLEL_MIN_NODES {
        hits.par_iter_mut()
            .enumerate()
            .for_each(|(i, h)| *h = one(i, h.map(|h| h.facet)));
    } else {
        hits.iter_mut()
            .enumerate()
            .for_each(|(i, h)| *h = one(i, h.map(|h| h.facet)));
    }
}

/// What the search of one pass knows: the buckets and each facet's bounding sphere.
struct Near<'a> {
    buckets: &'a Buckets,
    spheres: &'a [(V3, f64)],
}

/// The pair of one node: its nearest candidate facet (not one it is a corner of),
/// the penetration, the stiffness, the forces and the pair's stable step.
#[allow(clippy::too_many_arguments)]
fn node_hit(
    node: usize,
    own_stiffness: Option<f64>,
    previous: Option<usize>,
    main: &SurfaceSet,
    near: &Near,
    rules: &Rules,
    nodes: &Nodes,
    bodies: &[Body],
) -> Option<Hit> {
    let x = nodes.x[node];
    let mut best: Option<(usize, Projection)> = None;
    let mut corners = [V3::zeros(); 4];
    for f in previous.into_iter().chain(near.buckets.candidates(&x)) {
        let facet = &main.facets[f];
        // No point of a facet is nearer than its sphere: skip it when the best so far is.
        let (c, r) = near.spheres[f];
        if best.is_some_and(|(_, b)| (x - c).norm() - r >= b.distance) {
            continue;
        }
        if facet.nodes().contains(&node) {
            continue;
        }
        for (c, &n) in facet.nodes().iter().enumerate() {
            corners[c] = nodes.x[n];
        }
        let Some(pr) = project(&x, &corners[..facet.corners]) else {
            continue;
        };
        if best.is_none_or(|(_, b)| pr.distance < b.distance) {
            best = Some((f, pr));
        }
    }
    let (f, pr) = best?;
    let facet = &main.facets[f];
    // Nearest to the surface's boundary (an edge of one facet only): the node is
    // beside the surface, past its edge, neither in front of it nor behind it.
    if pr.on_edges & facet.free_edges != 0 {
        return None;
    }
    // The gap is the signed distance to the faceted surface, along the line from
    // the closest point to the node: the facet's normal when the node is over the
    // facet, the direction from an edge or corner when the closest point is on one.
    // So the penalty's energy ½ k p² is a function of the node's position alone
    // (continuous across edges, whichever facet of a tie is taken) and the contact
    // does no work of its own as nodes slide from facet to facet.
    let d = x - pr.point;
    // A node level with the facet's plane, beside it, is outside: its d·n is
    // round-off of either sign (a sub-triangle's normal is the facet's to 1e-16),
    // so inside needs d·n below −1e-6 |d|.
    let side = if d.dot(&pr.normal) < -1e-6 * pr.distance {
        -1.0
    } else {
        1.0
    };
    let (normal, distance) = if pr.distance > CONTACT_NORMAL_MIN_DISTANCE {
        (d * (side / pr.distance), side * pr.distance)
    } else {
        (pr.normal, d.dot(&pr.normal))
    };
    let gap = distance - rules.thickness;
    if gap >= rules.reach - rules.thickness {
        return None;
    }
    // The pair's stiffness: the node's own value, or the smaller of it and the
    // facet's (segment rule; the contact's set-up made sure one side has one).
    let facet_k = rules
        .segment_scale
        .and_then(|s| facet.segment_stiffness.map(|k| s * k));
    let stiffness = match (own_stiffness, facet_k) {
        (Some(a), Some(b)) => a.min(b),
        (Some(a), None) | (None, Some(a)) => a,
        (None, None) => return None,
    };
    // gᵀM⁻¹g along the normal: the node with n, the corners with −w_i n.
    let mut points = [PointRef::Node(node); 5];
    let mut states = [PathPoint {
        position: x,
        velocity: nodes.v[node],
    }; 5];
    let mut gradients = [normal; 5];
    let mut relative = nodes.v[node];
    for (c, &n) in facet.nodes().iter().enumerate() {
        points[c + 1] = PointRef::Node(n);
        states[c + 1] = PathPoint {
            position: nodes.x[n],
            velocity: nodes.v[n],
        };
        gradients[c + 1] = -normal * pr.weights[c];
        relative -= nodes.v[n] * pr.weights[c];
    }
    let count = facet.corners + 1;
    let w = inverse_mass(
        nodes,
        bodies,
        &points[..count],
        &states[..count],
        &gradients[..count],
    );
    // The free rigid bodies the pair acts on, each with its own part of gᵀM⁻¹g
    // (the pair's points on it alone): many pairs on one body act in parallel, so
    // `add_contact_forces` bounds the body's contact mode by their sum.
    let mut on_bodies = [(usize::MAX, 0.0); 2];
    for k in 0..count {
        let PointRef::Node(nk) = points[k] else {
            continue;
        };
        let Some(b) = nodes.owner[nk].filter(|&b| bodies[b].is_free()) else {
            continue;
        };
        if on_bodies.iter().any(|e| e.0 == b) {
            continue;
        }
        let Some(slot) = on_bodies.iter_mut().find(|e| e.0 == usize::MAX) else {
            break;
        };
        let mut sub_points = [points[0]; 5];
        let mut sub_states = [states[0]; 5];
        let mut sub_gradients = [gradients[0]; 5];
        let mut m = 0;
        for j in 0..count {
            if let PointRef::Node(nj) = points[j] {
                if nodes.owner[nj] == Some(b) {
                    sub_points[m] = points[j];
                    sub_states[m] = states[j];
                    sub_gradients[m] = gradients[j];
                    m += 1;
                }
            }
        }
        *slot = (
            b,
            inverse_mass(
                nodes,
                bodies,
                &sub_points[..m],
                &sub_states[..m],
                &sub_gradients[..m],
            ),
        );
    }
    let zeta = rules.damping_ratio;
    // A free node of the pair also carries its elements' stiffness (nodes slaved
    // to bodies move with the body, bounded by `body_modes`).
    let free = points[..count]
        .iter()
        .any(|p| matches!(*p, PointRef::Node(k) if nodes.owner[k].is_none()));
    let omega2 = stiffness * w + if free { rules.element_omega2 } else { 0.0 };
    let mut dt = if w > 0.0 {
        2.0 / omega2.sqrt() * ((1.0 + zeta * zeta).sqrt() - zeta)
    } else {
        f64::INFINITY
    };
    let penetration = -gap;
    let (mut elastic, mut viscous, mut friction) = (V3::zeros(), V3::zeros(), 0.0);
    if penetration > 0.0 {
        let n = normal;
        let f_elastic = stiffness * penetration;
        let v_n = relative.dot(&n);
        let c = if w > 0.0 {
            2.0 * zeta * (stiffness / w).sqrt()
        } else {
            0.0
        };
        // Damping never pulls the surfaces together: the normal force stays ≥ 0.
        let f_damping = (-c * v_n).max(-f_elastic);
        elastic = n * f_elastic;
        viscous = n * f_damping;
        if rules.friction > 0.0 {
            let normal = f_elastic + f_damping;
            let v_t = relative - n * v_n;
            let speed = v_t.norm();
            let scale = rules.friction * normal / speed.max(rules.friction_velocity);
            viscous -= v_t * scale;
            friction = scale * speed;
            let c_f = rules.friction * normal / rules.friction_velocity;
            if c_f > 0.0 && w > 0.0 {
                dt = dt.min(2.0 / (c_f * w));
            }
        }
    }
    Some(Hit {
        node,
        facet: f,
        projection: pr,
        normal,
        on_bodies,
        penetration,
        stiffness,
        dt,
        elastic,
        viscous,
        friction,
    })
}

/// The pair's forces: on the node, and their opposite on the facet's corners.
fn apply(forces: &mut Forces, bodies: &[Body], facet: &Facet, hit: &Hit) {
    let at = |n: usize| PointRef::Node(n);
    let zero = V3::zeros();
    forces.apply(bodies, at(hit.node), &zero, hit.elastic, Category::Contact);
    forces.apply(bodies, at(hit.node), &zero, hit.viscous, Category::Damping);
    for (c, &n) in facet.nodes().iter().enumerate() {
        let w = hit.projection.weights[c];
        forces.apply(bodies, at(n), &zero, -hit.elastic * w, Category::Contact);
        forces.apply(bodies, at(n), &zero, -hit.viscous * w, Category::Damping);
    }
}
