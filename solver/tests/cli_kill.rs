//! `armsim run` killed with SIGKILL at random moments: after every kill, each
//! result file present under its final name is whole, and the folder holds the
//! previous complete result or no sealed result at all (docs/reliability.md,
//! "Results: nothing half-written").
//!
//! The run is simulation 32 on the rigid arm, in-process, stopped at 0.3 s: about
//! 40 ms of wall time, most of it writing (the plot), so the kills land in the
//! simulation, in each of the three files and between them. The expectations come
//! from uninterrupted runs of the same command: the run is deterministic (checked
//! here first), so a file present after a kill must be that file byte for byte,
//! and a summary the same but for its wall-clock figures (those that differ
//! between two uninterrupted runs).

mod cli_helpers;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{Map, Value};

const KILLS: usize = 20;
/// The seed of the kill delays (any fixed value: the test is repeatable).
const SEED: u64 = 0x5eed_0032_0300;

fn tmp(tag: &str) -> PathBuf {
    cli_helpers::tmp("cli-kill", tag)
}

fn command(out: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_armsim"));
    c.args(["run", "32", "--stop", "0.3", "--in-process", "--out"])
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    c
}

/// Runs to the end; returns the wall time.
fn run_whole(out: &Path) -> Duration {
    let t = Instant::now();
    let status = command(out).status().expect("armsim runs");
    assert!(status.success(), "an uninterrupted run failed");
    t.elapsed()
}

/// xorshift64*: a few seeded numbers in [0, 1) need no crate.
struct Rng(u64);
impl Rng {
    fn unit(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The three result files of one run.
struct Result3 {
    csv: Vec<u8>,
    png: Vec<u8>,
    summary: Map<String, Value>,
}

fn read3(dir: &Path) -> Result3 {
    Result3 {
        csv: std::fs::read(dir.join("timeseries.csv")).unwrap(),
        png: std::fs::read(dir.join("plot.png")).unwrap(),
        summary: serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap(),
    }
}

fn without(m: &Map<String, Value>, keys: &BTreeSet<String>) -> Map<String, Value> {
    m.iter()
        .filter(|(k, _)| !keys.contains(*k))
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect()
}

/// A whole CSV: a header, then rows of as many fields as it has, every one a
/// number, ending with a line break.
fn check_csv(bytes: &[u8], reference: &[u8]) {
    let text = std::str::from_utf8(bytes).expect("CSV is UTF-8");
    assert!(text.ends_with('\n'), "the last row is cut");
    let mut lines = text.lines();
    let header = lines.next().expect("a header");
    let n = header.split(',').count();
    let mut rows = 0;
    for line in lines {
        let fields: Vec<&str> = line.split(',').collect();
        assert_eq!(fields.len(), n, "row {}: {line}", rows + 1);
        assert!(fields.iter().all(|f| f.parse::<f64>().is_ok()), "{line}");
        rows += 1;
    }
    // The closed loop samples t = 0 and the end of every 1 ms macro step.
    assert_eq!(rows, 301, "t = 0 and one row per millisecond of the 0.3 s");
    assert!(
        bytes == reference,
        "the CSV differs from the uninterrupted run's"
    );
}

/// A whole PNG: it decodes (every chunk's CRC, the image data to its end, IEND).
fn check_png(bytes: &[u8], reference: &[u8]) {
    let decoder = png::Decoder::new(bytes);
    let mut reader = decoder.read_info().expect("PNG header");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("PNG image data");
    assert_eq!((info.width, info.height), (1000, 800), "two 400 px panels");
    reader.finish().expect("PNG ends with IEND");
    assert!(
        bytes == reference,
        "the plot differs from the uninterrupted run's"
    );
}

#[test]
fn sigkill_at_random_moments_leaves_whole_files_and_the_next_run_cleans_up() {
    let root = tmp("run");
    // Two uninterrupted runs: the expectation, and a check of which summary keys
    // are wall-clock figures: `*_time_s` (wall time, FE, controller, output) and
    // the real-time factor (docs/armsim.md, docs/closed-loop.md). Only those may
    // differ between identical runs; equal by rounding is possible too, so the
    // set to ignore is the named one, not the observed difference.
    let (a, b) = (root.join("a"), root.join("b"));
    let walls = [run_whole(&a), run_whole(&b)];
    let (ra, rb) = (read3(&a.join("sim32")), read3(&b.join("sim32")));
    assert!(
        ra.csv == rb.csv && ra.png == rb.png,
        "the run is not deterministic"
    );
    let clock: BTreeSet<String> = ra
        .summary
        .keys()
        .filter(|k| k.ends_with("_time_s") || *k == "real_time_factor")
        .cloned()
        .collect();
    let differ: BTreeSet<String> = ra
        .summary
        .keys()
        .filter(|k| ra.summary[*k] != rb.summary[*k])
        .cloned()
        .collect();
    assert!(
        differ.is_subset(&clock),
        "non-timing keys differ between identical runs: {differ:?}"
    );
    let reference = without(&ra.summary, &clock);
    assert_eq!(ra.summary["complete"], Value::Bool(true));

    let out = root.join("killed");
    // The shorter: the first run of a test binary pays for cold caches.
    let wall = walls.iter().min().unwrap().as_secs_f64();
    let dir = out.join("sim32");
    let mut rng = Rng(SEED);
    let (mut exited_first, mut sealed, mut broken, mut temporaries, mut checked) = (0, 0, 0, 0, 0);
    for k in 0..KILLS {
        // Across the whole run, start to a little past its usual end.
        let delay = Duration::from_secs_f64(rng.unit() * 1.1 * wall);
        // Each kill hits a folder with a complete result (made by an
        // uninterrupted run, which also removes what the last kill left), so
        // what it leaves says where it landed: seal intact, before the writing
        // began; seal broken, while writing.
        run_whole(&out);
        let mut child = command(&out).spawn().expect("armsim starts");
        std::thread::sleep(delay);
        if child.try_wait().unwrap().is_some() {
            exited_first += 1;
        }
        // Child::kill sends SIGKILL: no handler runs, nothing is cleaned up.
        let _ = child.kill();
        child.wait().unwrap();

        let names: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        for name in &names {
            match name.as_str() {
                "timeseries.csv" => check_csv(&std::fs::read(dir.join(name)).unwrap(), &ra.csv),
                "plot.png" => check_png(&std::fs::read(dir.join(name)).unwrap(), &ra.png),
                "summary.json" => {
                    let s: Map<String, Value> =
                        serde_json::from_slice(&std::fs::read(dir.join(name)).unwrap())
                            .unwrap_or_else(|e| panic!("kill {k}: summary.json: {e}"));
                    assert_eq!(without(&s, &clock), reference, "kill {k}");
                }
                // A killed writer's temporary file, under its own name only.
                n if n.starts_with(".armsim-") && n.contains(".tmp-") => temporaries += 1,
                n => panic!("kill {k}: unexpected file {n}"),
            }
            checked += 1;
        }
        // The seal: a summary means the other two files are its run's.
        if names.iter().any(|n| n == "summary.json") {
            assert!(
                names.iter().any(|n| n == "timeseries.csv")
                    && names.iter().any(|n| n == "plot.png"),
                "kill {k}: a summary without its files: {names:?}"
            );
            sealed += 1;
        } else {
            broken += 1;
        }
    }
    // A temporary file of a writer that is gone, whatever the kills left: the
    // next run must remove it; one of a live writer (this process) must stay.
    let mut child = Command::new("true").spawn().unwrap();
    let dead = child.id();
    child.wait().unwrap();
    let stale = dir.join(format!(".armsim-plot.png.tmp-{dead}-Zz9Yy8"));
    let live = dir.join(format!(
        ".armsim-plot.png.tmp-{}-Aa1Bb2",
        std::process::id()
    ));
    std::fs::write(&stale, b"half a plot").unwrap();
    std::fs::write(&live, b"being written").unwrap();

    // Nothing was lost: the next run writes the whole result, and cleans up.
    run_whole(&out);
    let after = read3(&dir);
    assert!(after.csv == ra.csv && after.png == ra.png);
    assert_eq!(without(&after.summary, &clock), reference);
    let mut left: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(
        left,
        [
            live.file_name().unwrap().to_string_lossy().into_owned(),
            "plot.png".into(),
            "summary.json".into(),
            "timeseries.csv".into()
        ],
        "the stale temporaries are removed, the live one kept"
    );
    // The figures docs/reliability.md quotes.
    eprintln!(
        "{KILLS} kills over {:.0} ms runs: {} before the writing began, {broken} while writing (seal \
         broken), {exited_first} after the run had ended; {temporaries} temporary files left; \
         {checked} files checked",
        wall * 1e3,
        sealed - exited_first
    );
    // The kills must have hit both the simulation (seal intact, run not over) and
    // the writing (seal broken), or the test says little: the delays are fixed by
    // the seed, but the run's phases are not, so this guards against a machine or
    // a change that moves all of them into one phase.
    assert!(
        broken > 0 && sealed > exited_first,
        "{sealed} sealed, {broken} broken"
    );
    let _ = std::fs::remove_dir_all(&root);
}
