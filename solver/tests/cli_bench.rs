//! `armsim bench --solid`: the scaling benchmark's one JSON line (its timings are
//! not checked: a benchmark, not a timed test).

use std::process::Command;

#[test]
fn the_solid_bench_prints_one_json_line_with_the_same_bits_on_every_thread_count() {
    // 1000 hexahedra → 10 × 10 × 10, 11³ = 1331 nodes: enough that the engine
    // evaluates them on both threads (it does from 256), and it sums their forces in
    // element order, so 1 thread and 2 give the same positions bit for bit.
    let o = Command::new(env!("CARGO_BIN_EXE_armsim"))
        .args([
            "bench",
            "--solid",
            "--elements",
            "1000",
            "--steps",
            "3",
            "--rounds",
            "2",
        ])
        .env("RAYON_NUM_THREADS", "2")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8(o.stdout).unwrap();
    assert_eq!(out.lines().count(), 1, "{out}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["elements"], 1000);
    assert_eq!(v["divisions"], serde_json::json!([10, 10, 10]));
    assert_eq!(v["nodes"], 1331);
    assert_eq!(v["threads"], 2);
    assert_eq!(v["identical_bits"], true);
    // Two rounds, each with its own ratio; the reported one is the best rounds'.
    assert_eq!(v["rounds"], 2);
    assert_eq!(
        v["speedup_per_round"].as_array().map(|a| a.len()),
        Some(2),
        "{v}"
    );
    for key in [
        "ns_per_element_cycle_1_thread",
        "ns_per_element_cycle_all_threads",
        "dt_s",
    ] {
        assert!(v[key].as_f64().is_some_and(|x| x > 0.0), "{key}: {v}");
    }
    if cfg!(target_os = "linux") {
        assert!(v["peak_rss_mb"].as_f64().is_some_and(|x| x > 0.0), "{v}");
    }
}

#[test]
fn a_solid_bench_without_elements_or_with_zero_elements_or_rounds_is_refused() {
    for (args, names) in [
        (vec!["bench", "--solid"], "elements"),
        (vec!["bench", "--solid", "--elements", "0"], "elements"),
        (
            vec!["bench", "--solid", "--elements", "8", "--rounds", "0"],
            "rounds",
        ),
    ] {
        let o = Command::new(env!("CARGO_BIN_EXE_armsim"))
            .args(&args)
            .output()
            .unwrap();
        assert!(!o.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(names), "{args:?}: {err}");
    }
}
