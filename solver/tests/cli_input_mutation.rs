//! Mutated input files through the release `armsim` binary: 300 scenario files
//! (`armsim run FILE.json`) and arm data files (`armsim model --arm FILE`), each
//! made invalid by a mutation that cannot leave a valid file (`mutation::
//! always_invalid`, plus an unknown field for scenario files, whose structs all
//! refuse them). Each run must exit with code 1 (not 101, a panic, nor a signal)
//! and print exactly one line on stderr, `armsim: ` followed by the file's path.
//!
//! The cases are drawn by a fixed linear congruential generator, so a failure
//! names a case that can be run again.

mod mutation;

use std::path::Path;
use std::process::Command;

use mutation::{always_invalid, apply, choose, scenario_seeds, Mutation};
use serde_json::Value;

/// Knuth's MMIX LCG: the cases are the same on every run.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> usize {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 33) as usize
    }
}

/// `count` mutations of the seeds that `accept` lets through.
fn cases(
    seeds: &[(String, Value)],
    count: usize,
    seed: u64,
    accept: impl Fn(&Mutation) -> bool,
) -> Vec<(usize, Mutation, Vec<u8>)> {
    let mut rng = Lcg(seed);
    let mut out = Vec::new();
    while out.len() < count {
        let s = rng.next() % seeds.len();
        let doc = &seeds[s].1;
        let len = serde_json::to_string_pretty(doc).unwrap().len();
        let m = choose(doc, len, rng.next() as u8, rng.next(), rng.next());
        if accept(&m) {
            let bytes = apply(doc, &m);
            out.push((s, m, bytes));
        }
    }
    out
}

/// Runs armsim with `args`, the mutated file at `file`, and checks the outcome.
fn expect_one_line_error(file: &Path, args: &[&str], m: &Mutation) {
    let out = Command::new(env!("CARGO_BIN_EXE_armsim"))
        .args(args)
        .output()
        .expect("run armsim");
    let stderr = String::from_utf8_lossy(&out.stderr);
    // 1 is ExitCode::FAILURE; a panic exits 101 and a signal gives no code.
    assert_eq!(
        out.status.code(),
        Some(1),
        "{m:?}: {:?}\n{stderr}",
        out.status
    );
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 1, "{m:?}: {stderr}");
    let prefix = format!("armsim: {}: ", file.display());
    assert!(lines[0].starts_with(&prefix), "{m:?}: {stderr}");
}

#[test]
fn invalid_scenario_files_exit_1_with_one_line_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let seeds = scenario_seeds();
    // An unknown field too: every struct of a scenario file refuses them.
    let accept = |m: &Mutation| always_invalid(m) || matches!(m, Mutation::Unknown(_));
    let all = cases(&seeds, 200, 1, accept);
    let mut kinds = std::collections::HashSet::new();
    for (k, (s, m, bytes)) in all.iter().enumerate() {
        let file = dir.path().join(format!("case{k}_{}", seeds[*s].0));
        std::fs::write(&file, bytes).unwrap();
        let out = dir.path().join("out");
        // --in-process and --stop: were a case to be valid after all, it would
        // run for one macro step and exit 0, failing the test quickly.
        let args = [
            "run",
            file.to_str().unwrap(),
            "--in-process",
            "--stop",
            "0.001",
            "--out",
            out.to_str().unwrap(),
        ];
        expect_one_line_error(&file, &args, m);
        kinds.insert(std::mem::discriminant(m));
    }
    // Cuts, bytes, deep nesting and unknown fields were all tried.
    assert_eq!(kinds.len(), 4, "{kinds:?}");
}

#[test]
fn invalid_arm_files_exit_1_with_one_line_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let text =
        std::fs::read_to_string(format!("{}/data/arm.json", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let seeds = vec![("arm.json".to_string(), serde_json::from_str(&text).unwrap())];
    for (k, (_, m, bytes)) in cases(&seeds, 100, 2, always_invalid).iter().enumerate() {
        let file = dir.path().join(format!("case{k}_arm.json"));
        std::fs::write(&file, bytes).unwrap();
        expect_one_line_error(&file, &["model", "--arm", file.to_str().unwrap()], m);
    }
}

#[test]
fn a_scenario_file_that_is_not_there_or_too_large_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.json");
    let m = Mutation::Truncate(0);
    expect_one_line_error(&missing, &["run", missing.to_str().unwrap()], &m);
    // A sparse file one byte over the 256 MiB limit is refused before it is read
    // (read whole, it would take 256 MiB of memory for nothing).
    let big = dir.path().join("big.json");
    let f = std::fs::File::create(&big).unwrap();
    f.set_len((256 << 20) + 1).unwrap();
    expect_one_line_error(&big, &["run", big.to_str().unwrap()], &m);
}
