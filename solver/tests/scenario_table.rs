//! `scenario::TABLE3` is Table 3 of the paper: ids, load cases and durations equal
//! `../shared/data/paper_tables.json` (`simulations`), and the kinds follow them.

use std::path::PathBuf;

use serde_json::Value;
use solver::scenario::{lookup, Kind, TABLE3};

#[test]
fn table3_matches_the_shared_paper_tables() {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/paper_tables.json");
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e} — these tests need ../shared/data", path.display()));
    let v: Value = serde_json::from_str(&text).unwrap();
    let rows = v["simulations"]["rows"].as_array().unwrap();
    assert_eq!(rows.len(), TABLE3.len());
    for (row, sim) in rows.iter().zip(TABLE3.iter()) {
        assert_eq!(row[0].as_u64(), Some(sim.id as u64));
        assert_eq!(row[1].as_str(), Some(sim.load_case));
        assert_eq!(row[2].as_f64(), Some(sim.duration_s), "sim {}", sim.id);
        let case = sim.load_case;
        match sim.kind {
            Kind::Passive {
                muscle_damping,
                turn_deg,
                ..
            } => {
                assert!(case.starts_with("passive"));
                assert_eq!(muscle_damping, !case.contains("D = 0"));
                assert_eq!(
                    turn_deg,
                    if case.contains("flexion") {
                        140.0
                    } else {
                        25.0
                    }
                );
            }
            Kind::Isometric { angle_deg } => assert!(case.ends_with(&format!("{angle_deg} deg"))),
            Kind::Isokinetic { speed, .. } => assert!(case.contains(&format!("{speed} rad/s"))),
            Kind::ClosedLoop { .. } => assert!(sim.id >= 26),
        }
    }
    assert!(lookup(0).is_none() && lookup(35).is_none());
    assert_eq!(lookup(25).map(|s| s.id), Some(25));
}
