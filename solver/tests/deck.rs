//! Decks: bad input gives an error naming the path and the problem, never a panic;
//! a model written as a deck reads back identical.

use solver::fe::deck;
use solver::fe::error::DeckError;
use solver::fe::{SimError, Simulation};

fn deck_path(name: &str) -> String {
    format!("{}/tests/decks/{name}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn missing_node_names_the_path() {
    let err = deck::load(deck_path("bad_reference.json")).unwrap_err();
    // The file first, then the value's path in it.
    assert_eq!(
        err.to_string(),
        format!(
            "{}: elements[1].nodes[1]: node 9999 does not exist (the deck has 2 nodes)",
            deck_path("bad_reference.json")
        )
    );
    // The simulation constructor reports the same, typed.
    match Simulation::from_deck(deck_path("bad_reference.json")) {
        Err(SimError::Deck(e @ DeckError::InFile { .. })) => {
            assert_eq!(e.to_string(), err.to_string());
            assert_eq!(e.invalid_value().map(|v| v.0), Some("elements[1].nodes[1]"));
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn material_out_of_range_names_the_field() {
    let err = deck::load(deck_path("bad_poisson.json")).unwrap_err();
    assert_eq!(
        err.to_string(),
        format!(
            "{}: materials.bone.poisson: 0.7 is outside (−1, 0.5)",
            deck_path("bad_poisson.json")
        )
    );
}

#[test]
fn json_syntax_error_has_file_line_and_column() {
    let err = deck::load(deck_path("bad_syntax.json")).unwrap_err();
    let DeckError::Json {
        file, line, column, ..
    } = &err
    else {
        panic!("{err}")
    };
    assert!(file.ends_with("bad_syntax.json"));
    // Line 4 is `    {"position": [1.0, 0.0 0.0]}`: the third number, at column 28, lacks its comma.
    assert_eq!((*line, *column), (4, 28), "{err}");
    assert!(err.to_string().contains("bad_syntax.json:4:28"), "{err}");
}

#[test]
fn unreadable_file_and_unknown_field() {
    assert!(matches!(
        deck::load("/nonexistent/deck.json"),
        Err(DeckError::Io { .. })
    ));
    let err = deck::from_str(
        "inline",
        r#"{"nodes": [{"position": [0,0,0], "mas": 1.0}]}"#,
    )
    .unwrap_err();
    assert!(err.to_string().starts_with("inline:1:"), "{err}");
    assert!(err.to_string().contains("unknown field `mas`"), "{err}");
}

#[test]
fn semantic_errors_name_their_paths() {
    let cases = [
        (
            r#"{"nodes": [{"position": [0,0,0]}], "rigid_bodies": [{"nodes": [0]}, {"nodes": [0]}]}"#,
            "rigid_bodies[1].nodes[0]: node 0 already belongs to rigid body 0",
        ),
        (
            r#"{"nodes": [{"position": [0,0,0]}], "joints": [{"type": "spherical", "body_b": 3, "point": [0,0,0]}]}"#,
            "joints[0].body_b: rigid body 3 does not exist (the deck has 0)",
        ),
        (
            r#"{"nodes": [{"position": [0,0,0]}, {"position": [1,0,0]}], "elements": [{"type": "muscle", "origin": 0, "insertion": 1, "material": "flexor", "pcsa": 1e-4, "l_opt": 0.1, "c_sh": 0.5}]}"#,
            "elements[0].material: material \"flexor\" does not exist",
        ),
        (
            r#"{"nodes": [{"position": [0,0,0]}], "control": {"safety_factor": 1.5}}"#,
            "control.safety_factor: 1.5 is outside (0, 1]",
        ),
        (
            r#"{"nodes": [{"position": [0,0,0]}], "loads": [{"type": "node_force", "node": 0, "force": [1,0,0], "curve": {"type": "table", "points": [[1, 0], [0, 1]]}}]}"#,
            "loads[0].curve.points[1][0]: 0 does not increase on the previous point's 1",
        ),
    ];
    for (text, message) in cases {
        // The deck's name ("t") first, then the value's path.
        assert_eq!(
            deck::from_str("t", text).unwrap_err().to_string(),
            format!("t: {message}")
        );
    }
    // A free node that an element acts on but has no mass: caught when building.
    let massless = r#"{"nodes": [{"position": [0,0,0], "mass": 1}, {"position": [1,0,0]}],
        "elements": [{"type": "spring", "nodes": [0, 1], "stiffness": {"linear": 1.0}}]}"#;
    let err = Simulation::new(&deck::from_str("t", massless).unwrap()).unwrap_err();
    assert!(err.to_string().contains("nodes[1].mass"), "{err}");
}

#[test]
fn decks_round_trip() {
    for name in ["mass_spring.json", "pendulum.json", "beam_pair.json"] {
        let model = deck::load(deck_path(name)).unwrap();
        let again = deck::from_str("round trip", &deck::to_string(&model)).unwrap();
        assert_eq!(model, again, "{name}");
    }
}

#[test]
fn mutated_decks_never_panic() {
    // Every number of the example decks replaced in turn by values a careless deck
    // could hold: each either loads (and then builds and runs a few steps) or gives
    // a typed error; a panic fails the test.
    let bad = ["-1", "0", "1e308", "-1e308", "9999", "0.5", "1.0e-300", "2"];
    for name in ["mass_spring.json", "pendulum.json", "beam_pair.json"] {
        let text = std::fs::read_to_string(deck_path(name)).unwrap();
        let bytes = text.as_bytes();
        let mut spans = Vec::new();
        let mut i = 0;
        while i < bytes.len() {
            let starts_number = (bytes[i].is_ascii_digit() || bytes[i] == b'-')
                && (i == 0 || !bytes[i - 1].is_ascii_alphanumeric());
            if starts_number {
                let start = i;
                while i < bytes.len() && (bytes[i].is_ascii_digit() || b"-+.eE".contains(&bytes[i]))
                {
                    i += 1;
                }
                spans.push((start, i));
            } else {
                i += 1;
            }
        }
        assert!(spans.len() > 10, "{name}: found {} numbers", spans.len());
        let mut outcomes = (0, 0);
        for &(start, end) in &spans {
            for value in bad {
                let mutated = format!("{}{}{}", &text[..start], value, &text[end..]);
                match deck::from_str(name, &mutated) {
                    Err(e) => {
                        assert!(!e.to_string().is_empty());
                        outcomes.1 += 1;
                    }
                    Ok(mut model) => {
                        // A few hundred steps at most (a mutated dt_max may be 1e-300).
                        model.control.dt_max = Some(model.control.dt_max.unwrap_or(1e-3).min(1e-3));
                        match Simulation::new(&model) {
                            Ok(mut sim) => {
                                for _ in 0..200 {
                                    if sim.step().is_err() {
                                        break;
                                    }
                                }
                            }
                            Err(e) => assert!(!e.to_string().is_empty()),
                        }
                        outcomes.0 += 1;
                    }
                }
            }
        }
        assert!(outcomes.0 > 0 && outcomes.1 > 0, "{name}: {outcomes:?}");
    }
}

#[test]
fn the_documented_example_deck_loads_and_runs() {
    // docs/fe-engine.md §2 shows every kind of deck item; it must stay a valid deck.
    let doc = std::fs::read_to_string(format!(
        "{}/../docs/fe-engine.md",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let start = doc.find("```json\n").expect("the example block") + "```json\n".len();
    let end = start + doc[start..].find("```").unwrap();
    let model = deck::from_str("docs/fe-engine.md", &doc[start..end]).unwrap();
    assert_eq!(
        (
            model.elements.len(),
            model.rigid_bodies.len(),
            model.joints.len(),
            model.loads.len()
        ),
        (6, 2, 1, 4)
    );
    let mut sim = Simulation::new(&model).unwrap();
    sim.run().unwrap();
    assert_eq!(sim.time(), 0.01);
    assert_eq!(sim.history().rows.len(), 11);
}
