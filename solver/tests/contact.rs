//! Penalty contact against closed-form results: a block at rest on a plane, a
//! block sliding down a tilted plane with and without friction, and the
//! errors a contact reports (a penetration past its bound, bad surfaces).
//! Each test states the value it compares with and where it comes from.

mod contact_models;

use contact_models::{add_block, add_plane, contact, rubber, G};
use nalgebra::Vector3;
use solver::fe::elements::hex8::FACES;
use solver::fe::model::{Control, Load, MassLump, Model, Node, Penalty, RigidBody, Surface};
use solver::fe::{SimError, Simulation};

type V3 = Vector3<f64>;

#[test]
fn a_block_at_rest_on_a_plane_carries_its_weight_within_the_bound() {
    // A 20 × 20 × 10 mm block (4 × 4 × 2 hexahedra, 4 g) settles under gravity on a
    // fixed plane, with contact damping at critical so that it comes to rest. At
    // rest the contact carries the weight: Σ normal forces = m g = 4e-3 · 9.81 N
    // (the only vertical force on the block besides gravity). Each bottom node's
    // penalty is the segment rule on its own faces (the floor has no solid):
    // k = 0.1 K A²/V = 0.1 K h with K = E/(3(1 − 2ν)) = 1e5/1.2 Pa and h = 5 mm:
    // 41.7 N/m; with a nodal mass of 6.25e-5 kg, ω = √(k/m) ≈ 820 rad/s, so at
    // ζ = 1 the settling has decayed by e^(−ωt) ≈ e^(−240) at t = 0.3 s. What is
    // left is the block's own ringing (≈ 1 kHz, bulk viscosity only) from a drop
    // of 0.04 mm: hence 0.5 %.
    let mut model = Model::default();
    add_plane(&mut model, "floor", V3::zeros(), V3::z(), 0.05);
    add_block(
        &mut model,
        "block",
        V3::new(-0.01, -0.01, 0.0),
        V3::new(0.02, 0.02, 0.01),
        [4, 4, 2],
        rubber(1e5),
    );
    let mut c = contact("floor", "block");
    c.damping_ratio = 1.0;
    model.contacts.push(c);
    model.loads.push(Load::Gravity {
        acceleration: V3::new(0.0, 0.0, -G),
        start: 0.0,
    });
    model.control = Control {
        energy_error_threshold: None,
        ..Control::default()
    };
    let mut sim = Simulation::new(&model).unwrap();
    let mass: f64 = (0..model.nodes.len())
        .filter(|&n| sim.body(0).is_none_or(|b| !b.nodes.contains(&n)))
        .map(|n| sim.node_mass(n).unwrap())
        .sum();
    assert!((mass - 4e-3).abs() < 1e-12, "block mass {mass}");
    sim.advance(0.3).unwrap();
    let r = sim.contact_report(0).unwrap();
    let weight = mass * G;
    assert!(
        (r.normal_force - weight).abs() < 5e-3 * weight,
        "contact {} N against m g = {weight} N",
        r.normal_force
    );
    // All 25 bottom nodes touch; the resultant on the block is vertical.
    assert_eq!(r.active, 25);
    assert!((r.force.z - weight).abs() < 5e-3 * weight && r.force.xy().norm() < 1e-9);
    // Penetration: 25 nodes of equal k carry m g, so their mean is
    // p̄ = m g/(25 k) = 3.77e-5 m; the deepest is between p̄ and 2p̄ (the corner and
    // edge nodes carry less than the middle ones). The bound is a quarter of the
    // shortest facet edge on either side (the block's 5 mm): 1.25 mm, far above it.
    let k = 0.1 * (1e5 / 1.2) * 5e-3;
    let mean = weight / (25.0 * k);
    assert!(
        r.max_penetration > mean && r.max_penetration < 2.0 * mean,
        "{} against p̄ = {mean}",
        r.max_penetration
    );
    let bound = sim.contact_bound(0).unwrap();
    assert!((bound - 1.25e-3).abs() < 1e-15);
}

/// A rigid cube of side `2a` and mass `m` resting on the plane through the origin
/// with normal `n`, its faces as surface `block`; returns the body index.
fn add_rigid_cube(model: &mut Model, n: V3, along: V3, a: f64, m: f64) -> usize {
    let e3 = n.normalize();
    let e1 = (along - e3 * along.dot(&e3)).normalize();
    let e2 = e3.cross(&e1);
    let first = model.nodes.len();
    // Corners in the hexahedron order of mesh::block (bottom face, then top).
    for (u, v, w) in [
        (-1.0, -1.0, 0.0),
        (1.0, -1.0, 0.0),
        (1.0, 1.0, 0.0),
        (-1.0, 1.0, 0.0),
        (-1.0, -1.0, 2.0),
        (1.0, -1.0, 2.0),
        (1.0, 1.0, 2.0),
        (-1.0, 1.0, 2.0),
    ] {
        let p = e1 * (u * a) + e2 * (v * a) + e3 * (w * a);
        model.nodes.push(Node::at(p.x, p.y, p.z));
    }
    let i = (a * a * 2.0 / 3.0) * m; // (2a)² m/6 about each axis through the centre
    let center = e3 * a;
    model.rigid_bodies.push(RigidBody {
        name: "block".into(),
        nodes: (first..first + 8).collect(),
        extra_mass: vec![MassLump {
            mass: m,
            center,
            inertia: [[i, 0.0, 0.0], [0.0, i, 0.0], [0.0, 0.0, i]],
        }],
        ..RigidBody::default()
    });
    model.surfaces.push(Surface {
        name: "block".into(),
        facets: FACES
            .iter()
            .map(|f| f.iter().map(|&c| first + c).collect())
            .collect(),
        ..Surface::default()
    });
    model.rigid_bodies.len() - 1
}

/// A rigid cube (20 mm, 0.1 kg) released at rest on a plane tilted by `alpha`,
/// with Coulomb friction `mu`, run for `t_end`: the simulation, the downhill
/// direction and the block's body index.
fn block_on_slope(alpha: f64, mu: f64, zeta: f64, t_end: f64) -> (Simulation, V3, usize) {
    let n = V3::new(alpha.sin(), 0.0, alpha.cos());
    let downhill = V3::new(alpha.cos(), 0.0, -alpha.sin());
    let mut model = Model::default();
    add_plane(&mut model, "slope", V3::zeros(), n, 0.3);
    let body = add_rigid_cube(&mut model, n, downhill, 0.01, 0.1);
    let mut c = contact("slope", "block");
    c.penalty = Penalty::Stiffness(1e4);
    c.friction = mu;
    c.damping_ratio = zeta;
    model.contacts.push(c);
    model.loads.push(Load::Gravity {
        acceleration: V3::new(0.0, 0.0, -G),
        start: 0.0,
    });
    model.control.dt_max = Some(1e-3);
    let mut sim = Simulation::new(&model).unwrap();
    sim.advance(t_end).unwrap();
    (sim, downhill, body)
}

#[test]
fn a_frictionless_block_slides_down_a_tilted_plane_at_g_sin_alpha_and_keeps_its_energy() {
    // Frictionless: every contact force is along the plane's normal, so the block's
    // downhill acceleration is g sin α exactly, and s = ½ g sin α t² = 0.0981 m at
    // t = 0.2 s, α = 30°. Central differences integrate a constant acceleration
    // exactly at a constant step; the step here is set by the contact pairs (it
    // changes by round-off only), hence 1e-9 relative.
    let alpha = 30f64.to_radians();
    let t = 0.2;
    let (mut sim, downhill, b) = block_on_slope(alpha, 0.0, 0.0, t);
    let s = (sim.body(b).unwrap().center - V3::new(0.0, 0.0, 0.0)).dot(&downhill)
        - (V3::new(alpha.sin(), 0.0, alpha.cos()) * 0.01).dot(&downhill);
    let expected = 0.5 * G * alpha.sin() * t * t;
    assert!(
        (s - expected).abs() < 1e-9 * expected,
        "s = {s}, ½ g sin α t² = {expected}"
    );
    // The block dropped into its penalty springs when released and rings on them
    // (no damping): the energy stays, the balance error of central differences
    // being O((ωΔt)²/4) of the ringing's energy, a small part of the 0.049 J of
    // gravity work.
    let e = sim.energies();
    assert!(e.balance_error < 1e-4, "{e:?}");
    // Gravity's work is m g sin α · s at the energies' time (one step behind).
    let s_e = 0.5 * G * alpha.sin() * e.time * e.time;
    assert!(
        (e.external - 0.1 * G * alpha.sin() * s_e).abs() < 1e-3 * e.external,
        "{e:?}"
    );
    let r = sim.contact_report(0).unwrap();
    assert_eq!(r.active, 4);
    assert!(r.max_penetration < sim.contact_bound(0).unwrap());
    assert_eq!(r.friction_force, 0.0);
}

#[test]
fn with_friction_the_block_slides_at_g_sin_alpha_minus_mu_g_cos_alpha() {
    // Coulomb friction μ = 0.2 < tan 30°: the block slides from the start, at
    // a = g (sin α − μ cos α) = 3.206 m/s², s = ½ a t² = 0.0641 m at 0.2 s.
    // Friction at the bottom face tips the block forward on its penalty springs;
    // contact damping at critical (ζ = 1) lets the tilt settle instead of rocking
    // (undamped, the rocking makes N and the sliding speed correlate). Friction is
    // regularised below v_ε = 1 mm/s (μN v/v_ε there), which the block passes in
    // v_ε/a = 0.3 ms: it gains at most μ g cos α · 0.3 ms / 2 = 2.6e-4 m/s over the
    // exact law, i.e. 5e-5 m over 0.2 s (8e-4 of s); hence 2e-3.
    let alpha = 30f64.to_radians();
    let (mu, t) = (0.2, 0.2);
    let (mut sim, downhill, b) = block_on_slope(alpha, mu, 1.0, t);
    let s = sim.body(b).unwrap().center.dot(&downhill)
        - (V3::new(alpha.sin(), 0.0, alpha.cos()) * 0.01).dot(&downhill);
    let expected = 0.5 * G * (alpha.sin() - mu * alpha.cos()) * t * t;
    assert!(
        (s - expected).abs() < 2e-3 * expected,
        "s = {s}, ½ a t² = {expected}"
    );
    // Friction dissipates μ N s = μ m g cos α · s (at the energies' time); the
    // contact damping adds what the release and the tilting put into the springs:
    // at most the drop m g cos α · p₀ with p₀ = m g cos α/(4k) (1.8e-5 J, 0.2 %)
    // plus the tilt's spring energy of the same order, hence 0.5 %.
    let e = sim.energies();
    let s_e = 0.5 * G * (alpha.sin() - mu * alpha.cos()) * e.time * e.time;
    let dissipated = mu * 0.1 * G * alpha.cos() * s_e;
    assert!(
        (e.damping - dissipated).abs() < 5e-3 * dissipated,
        "{e:?} vs {dissipated}"
    );
    assert!(e.balance_error < 1e-4, "{e:?}");
    let r = sim.contact_report(0).unwrap();
    assert!((r.friction_force - mu * r.normal_force).abs() < 1e-9 * r.normal_force);
}

#[test]
fn a_penetration_past_the_bound_stops_the_run_naming_the_pair_and_the_time() {
    // The rigid cube thrown at the floor at 2 m/s on springs of 10 N/m per
    // corner: its 0.1 kg would need v √(m/4k) = 0.2 m of travel to stop, far past
    // the 5 mm bound (a quarter of its 20 mm edge). The run stops when the first
    // node passes it, about 5 mm / 2 m/s = 2.5 ms after the impact.
    let mut model = Model::default();
    add_plane(&mut model, "floor", V3::zeros(), V3::z(), 0.3);
    add_rigid_cube(&mut model, V3::z(), V3::x(), 0.01, 0.1);
    model.rigid_bodies[1].velocity = V3::new(0.0, 0.0, -2.0);
    let mut c = contact("floor", "block");
    c.penalty = Penalty::Stiffness(10.0);
    model.contacts.push(c);
    model.control.dt_max = Some(1e-4);
    let mut sim = Simulation::new(&model).unwrap();
    assert!((sim.contact_bound(0).unwrap() - 5e-3).abs() < 1e-15);
    match sim.advance(0.1) {
        Err(SimError::Penetration {
            time,
            contact,
            node,
            surface,
            depth,
            bound,
            ..
        }) => {
            assert_eq!(contact, "block on floor");
            assert_eq!(surface, "floor");
            assert!((4..8).contains(&node), "a bottom corner, not {node}");
            assert!(depth > bound && depth < bound + 2e-4, "{depth} vs {bound}");
            assert!((time - 2.5e-3).abs() < 2e-4, "t = {time}");
        }
        other => panic!("expected a penetration error, got {other:?}"),
    }
}

#[test]
fn contacts_that_make_no_sense_are_named() {
    // Each spoils a valid block-on-floor model in one way; the error names the
    // field and says what is wrong.
    let base = || {
        let mut m = Model::default();
        add_plane(&mut m, "floor", V3::zeros(), V3::z(), 0.05);
        add_rigid_cube(&mut m, V3::z(), V3::x(), 0.01, 0.1);
        let mut c = contact("floor", "block");
        c.penalty = Penalty::Stiffness(1e3);
        m.contacts.push(c);
        m.control.dt_max = Some(1e-4);
        m
    };
    assert!(Simulation::new(&base()).is_ok());
    type Spoil = Box<dyn Fn(&mut Model)>;
    let cases: Vec<(Spoil, &str, &str)> = vec![
        (
            Box::new(|m| m.contacts[0].surface = "ceiling".into()),
            "contacts[0].surface",
            "\"ceiling\" is not in surfaces",
        ),
        (
            Box::new(|m| m.contacts[0].nodes = Some(vec![4])),
            "contacts[0]",
            "exactly one of nodes",
        ),
        (
            Box::new(|m| {
                m.contacts[0].nodes_of = None;
                m.contacts[0].nodes = Some(vec![4]);
                m.contacts[0].two_way = true;
            }),
            "contacts[0].two_way",
            "needs nodes_of",
        ),
        (
            Box::new(|m| m.contacts[0].penalty = Penalty::default()),
            "contacts[0].penalty",
            "use layer or stiffness",
        ),
        (
            Box::new(|m| m.contacts[0].penalty = Penalty::Stiffness(-1.0)),
            "contacts[0].penalty.stiffness",
            "must be positive",
        ),
        (
            Box::new(|m| m.surfaces[1].facets[2].reverse()),
            "surfaces[1].facets",
            "disagrees",
        ),
        (
            Box::new(|m| m.surfaces[1].name = "floor".into()),
            "surfaces[1].name",
            "names an earlier surface",
        ),
        (
            Box::new(|m| m.outputs.contacts = vec![1]),
            "outputs.contacts[0]",
            "contact 1 does not exist",
        ),
    ];
    for (spoil, path, message) in cases {
        let mut m = base();
        spoil(&mut m);
        match Simulation::new(&m) {
            Err(SimError::Deck(solver::fe::DeckError::Invalid {
                path: p,
                message: msg,
            })) => {
                assert!(p.starts_with(path), "{p}: {msg} (expected {path})");
                assert!(msg.contains(message), "{p}: {msg} (expected {message})");
            }
            other => panic!("expected an error at {path}, got {other:?}"),
        }
    }
}

#[test]
fn contact_forces_and_energy_are_columns_of_the_history() {
    // The block at rest on the floor of the first test, recorded every 50 ms: the
    // contact's columns hold what its report says, and the energy columns gain the
    // contact's (the penalty's Σ ½ k p², here the work done on it).
    let mut model = Model::default();
    add_plane(&mut model, "floor", V3::zeros(), V3::z(), 0.05);
    add_rigid_cube(&mut model, V3::z(), V3::x(), 0.01, 0.1);
    let mut c = contact("floor", "block");
    c.penalty = Penalty::Stiffness(1e3);
    c.damping_ratio = 1.0;
    model.contacts.push(c);
    model.loads.push(Load::Gravity {
        acceleration: V3::new(0.0, 0.0, -G),
        start: 0.0,
    });
    model.control.dt_max = Some(1e-4);
    model.outputs.interval = Some(0.05);
    model.outputs.contacts = vec![0];
    model.outputs.energies = true;
    let mut sim = Simulation::new(&model).unwrap();
    sim.advance(0.2).unwrap();
    let r = sim.contact_report(0).unwrap();
    let h = sim.history();
    let last = |name: &str| *h.series(name).unwrap().last().unwrap();
    assert_eq!(last("contact0.normal_force"), r.normal_force);
    assert_eq!(last("contact0.fz"), r.force.z);
    assert_eq!(last("contact0.active"), 4.0);
    assert_eq!(last("contact0.penetration"), r.max_penetration);
    // At rest: 4 springs of 1e3 N/m carry m g = 0.981 N, p = 0.245 mm each, and
    // hold ½ k p² · 4 = 1.2e-4 J, which the energy account books as contact energy.
    let p = 0.1 * G / 4e3;
    assert!((r.max_penetration - p).abs() < 1e-3 * p, "{r:?}");
    let energy = 2.0 * 1e3 * p * p;
    assert!((last("contact0.energy") - energy).abs() < 1e-3 * energy);
    assert!(
        (last("energy.contact") - energy).abs() < 1e-2 * energy,
        "{}",
        last("energy.contact")
    );
}

#[test]
fn a_contact_deck_in_json_reads_as_documented_and_round_trips() {
    // docs/fe-engine.md §2's contact fields, written by hand: a 1 kg point on a
    // fixed square, 2 mm above it, falling under gravity onto a 1e4 N/m penalty.
    // It lands at t = √(2 · 0.002/9.81) = 20.2 ms and then carries its weight:
    // after settling (ζ = 1) the penetration is m g/k = 0.981 mm.
    let text = r#"{
      "nodes": [
        {"position": [-1, -1, 0]}, {"position": [1, -1, 0]}, {"position": [1, 1, 0]},
        {"position": [-1, 1, 0]}, {"position": [0, 0, 0.002], "mass": 1.0}
      ],
      "rigid_bodies": [{"name": "floor", "nodes": [0, 1, 2, 3], "motion": {"type": "fixed"}}],
      "surfaces": [{"name": "floor", "facets": [[0, 1, 2, 3]]}],
      "contacts": [{"name": "point on floor", "surface": "floor", "nodes": [4],
                    "penalty": {"stiffness": 1e4}, "damping_ratio": 1.0,
                    "max_penetration": 0.005}],
      "loads": [{"type": "gravity", "acceleration": [0, 0, -9.81]}],
      "outputs": {"interval": 0.01, "contacts": [0]},
      "control": {"end_time": 0.3, "dt_max": 1e-4}
    }"#;
    let model = solver::fe::deck::from_str("point.json", text).unwrap();
    let again = solver::fe::deck::from_str("again.json", &solver::fe::deck::to_string(&model));
    assert_eq!(again.unwrap(), model);
    let mut sim = Simulation::new(&model).unwrap();
    sim.run().unwrap();
    let p = 9.81 / 1e4;
    let r = sim.contact_report(0).unwrap();
    assert!((r.max_penetration - p).abs() < 1e-6 * p, "{r:?}");
    assert!((r.normal_force - 9.81).abs() < 1e-5);
    // The contact column reads zero before the landing and the weight after.
    let f = sim.history().series("contact0.normal_force").unwrap();
    assert_eq!(f[1], 0.0);
    assert!((f.last().unwrap() - 9.81).abs() < 1e-5);
}

#[test]
fn contact_forces_are_the_same_bits_on_one_thread_and_on_two() {
    // A block of 16 × 16 × 2 hexahedra (642 surface nodes: its contact pass runs
    // in parallel) settling on the floor with damping and friction: the run on one
    // thread and on two give
    // the same positions to the last bit (each node's pair is found on its own and
    // the forces are added in node order).
    let build = || {
        let mut model = Model::default();
        add_plane(&mut model, "floor", V3::zeros(), V3::z(), 0.1);
        add_block(
            &mut model,
            "block",
            V3::new(-0.04, -0.04, 0.0),
            V3::new(0.08, 0.08, 0.01),
            [16, 16, 2],
            rubber(1e5),
        );
        let mut c = contact("floor", "block");
        c.damping_ratio = 1.0;
        c.friction = 0.3;
        model.contacts.push(c);
        model.loads.push(Load::Gravity {
            acceleration: V3::new(0.0, 0.0, -G),
            start: 0.0,
        });
        model
    };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let model = build();
            let mut sim = Simulation::new(&model).unwrap();
            sim.advance(0.03).unwrap();
            let r = sim.contact_report(0).unwrap();
            assert!(r.active > 100, "{r:?}");
            (0..model.nodes.len())
                .map(|n| sim.node_position(n).unwrap())
                .collect::<Vec<_>>()
        })
    };
    let (one, two) = (run(1), run(2));
    assert!(one.iter().zip(&two).all(|(a, b)| a == b));
}

#[test]
fn a_block_on_a_block_carries_its_weight_through_a_two_way_contact() {
    // Two 20 × 20 × 10 mm blocks (4 g each) stacked on the floor; between them a
    // surface-to-surface contact both ways (each block's nodes against the other's
    // faces). At rest the interface carries the top block's weight, 4e-3 · 9.81 N,
    // shared by the two passes, and the floor both blocks' (the same 0.5 % of
    // settling as the single block). Both passes take part: each side's nodes push
    // on the other's faces.
    let mut model = Model::default();
    add_plane(&mut model, "floor", V3::zeros(), V3::z(), 0.05);
    add_block(
        &mut model,
        "lower",
        V3::new(-0.01, -0.01, 0.0),
        V3::new(0.02, 0.02, 0.01),
        [4, 4, 2],
        rubber(1e5),
    );
    // Offset by half an element so that the nodes of one face fall inside the
    // other's facets, not onto its nodes.
    add_block(
        &mut model,
        "upper",
        V3::new(-0.0075, -0.0075, 0.01),
        V3::new(0.015, 0.015, 0.01),
        [3, 3, 2],
        rubber(1e5),
    );
    let mut floor = contact("floor", "lower");
    floor.damping_ratio = 1.0;
    let mut between = contact("lower", "upper");
    between.two_way = true;
    between.damping_ratio = 1.0;
    model.contacts = vec![floor, between];
    model.loads.push(Load::Gravity {
        acceleration: V3::new(0.0, 0.0, -G),
        start: 0.0,
    });
    model.control.energy_error_threshold = None;
    let mut sim = Simulation::new(&model).unwrap();
    sim.advance(0.3).unwrap();
    // The upper block: 15 × 15 × 10 mm of 1000 kg/m³ = 2.25 g.
    let (upper, lower) = (2.25e-3 * G, 4e-3 * G);
    let r = sim.contact_report(1).unwrap();
    assert!(
        (r.normal_force - upper).abs() < 5e-3 * upper,
        "{r:?} vs {upper}"
    );
    // The resultant on the first side (`nodes_of`, the upper block) holds it up.
    assert!((r.force.z - upper).abs() < 5e-3 * upper, "{r:?}");
    let f = sim.contact_report(0).unwrap();
    assert!(
        (f.normal_force - upper - lower).abs() < 5e-3 * (upper + lower),
        "{f:?}"
    );
    // Both passes: the upper block's 16 bottom nodes and the 9 top nodes of the
    // lower block under it.
    assert_eq!(r.active, 25, "{r:?}");
}
