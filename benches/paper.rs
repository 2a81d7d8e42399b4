//! Benchmark: the paper's Tables 1–3 next to bempd, as a user runs them.
//!
//! Each benchmark of the paper is run as `bempd run CASE --quiet --out DIR`
//! by the release binary of this build (outputs written, as a user gets
//! them), `--reps` times (default 3). A run's CPU time is the user plus
//! system time of the child process (`wait4`), which is what the paper's
//! Tables 1–3 report for its serial Fortran code; its wall time is the
//! elapsed time of the child. The table gives the range and median of
//! both, the speedup (the paper's CPU time over bempd's) at the slowest
//! and fastest run, whether the slowest run is at least 1000× faster,
//! peak RSS, and the broken bonds of the run (the same in every run of a
//! case: a check that the runs timed did the same work).
//!
//! The machine this was written on is shared and its speed drifts by up
//! to 2× over minutes (PERFORMANCE.md §1). `--gauge BIN` runs a second
//! build of bempd (say the previous commit's, `git worktree add` and
//! `cargo build --release` there) beside each run, alternating which goes
//! first, and prints the median of the paired CPU ratios: a change of the
//! code, apart from the drift.
//!
//! Every run's figures are also written to
//! `target/tmp/paper/results.json`.
//!
//! Options (after `--`): `--reps N`, `--gauge BIN`, `--only TEXT` (the
//! benchmarks whose label contains TEXT), `--quick` (one run each, and
//! not the two Kalthoff–Winkler full-PD and 1.25 mm runs of 20–30 s).
//!
//! `cargo bench --bench paper [-- --reps 5 --gauge /tmp/gauge/target/release/bempd]`

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

mod common;

/// One benchmark of the paper (its table in the label), its CPU time there (s) and the
/// shipped case (or a variant of one) that has its discretization.
struct Benchmark {
    label: &'static str,
    paper_cpu_s: f64,
    case: &'static str,
    /// Line replacements that turn the shipped case into the paper's
    /// discretization (each must match once).
    edits: &'static [(&'static str, &'static str)],
    /// Longer than 15 s a run: left out by `--quick`.
    long: bool,
}

/// The paper's CPU times: Table 1 (harmonic vibration of the cantilever),
/// Table 2 (notched plate), Table 3 (Kalthoff–Winkler); SPEC §6 rounds
/// them. Where bempd's discretization differs from the paper's, PERFORMANCE.md §1
/// says how.
const BENCHMARKS: &[Benchmark] = &[
    Benchmark {
        label: "cantilever BEM-PD (T1)",
        paper_cpu_s: 58.53,
        case: "cases/cantilever/two_sub_harmonic.toml",
        edits: &[],
        long: false,
    },
    Benchmark {
        // the paper's 61 BEM nodes at 3.0 m: 40 boundary + 7 × 3 internal
        label: "cantilever BEM only, 3.0 m (T1)",
        paper_cpu_s: 500.83,
        case: "cases/cantilever/bem_only_harmonic.toml",
        edits: &[
            ("spacing = 1.5", "spacing = 3.0"),
            ("internal = [15, 3]", "internal = [7, 3]"),
            ("name = \"bem_only_harmonic\"", "name = \"bem_only_harmonic_dx3\""),
        ],
        long: false,
    },
    Benchmark {
        label: "cantilever BEM only, shipped 1.5 m (T1)",
        paper_cpu_s: 500.83,
        case: "cases/cantilever/bem_only_harmonic.toml",
        edits: &[],
        long: false,
    },
    Benchmark {
        label: "cantilever PD only (T1)",
        paper_cpu_s: 13_266.78,
        case: "cases/cantilever/pd_only_harmonic.toml",
        edits: &[],
        long: false,
    },
    Benchmark {
        label: "notched plate BEM-PD (T2)",
        paper_cpu_s: 5_088.19,
        case: "cases/notched_plate/bem_pd_12mpa.toml",
        edits: &[],
        long: false,
    },
    Benchmark {
        label: "notched plate full PD (T2)",
        paper_cpu_s: 37_679.53,
        case: "cases/notched_plate/pd_12mpa.toml",
        edits: &[],
        long: false,
    },
    Benchmark {
        label: "Kalthoff-Winkler BEM-PD, 2 mm (T3)",
        paper_cpu_s: 3_350.16,
        case: "cases/kalthoff_winkler/bem_pd_2mm.toml",
        edits: &[],
        long: false,
    },
    Benchmark {
        label: "Kalthoff-Winkler BEM-PD, shipped 1.25 mm (T3)",
        paper_cpu_s: 3_350.16,
        case: "cases/kalthoff_winkler/bem_pd.toml",
        edits: &[],
        long: true,
    },
    Benchmark {
        label: "Kalthoff-Winkler full PD (T3)",
        paper_cpu_s: 33_266.78,
        case: "cases/kalthoff_winkler/pd.toml",
        edits: &[],
        long: true,
    },
];

/// The speedup the paper's benchmarks are to reach (issue 6 of the tracker).
const TARGET: f64 = 1000.0;

/// One run of a binary on a case.
struct Run {
    cpu_s: f64,
    wall_s: f64,
    max_rss_kb: i64,
    broken: Option<u64>,
}

/// Runs `bin run case --quiet --out out` and waits for it with `wait4`,
/// which returns the child's own resource use (so the child is reaped by
/// `wait4`, not by `Child::wait`, which clippy cannot see).
#[allow(clippy::zombie_processes)]
fn run_once(bin: &Path, case: &Path, out: &Path) -> Run {
    let t0 = Instant::now();
    let child = Command::new(bin)
        .arg("run")
        .arg(case)
        .arg("--quiet")
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {}: {e}", bin.display()));
    let mut status = 0;
    // SAFETY: rusage is plain data, filled by the kernel
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: the pid is our child's, not yet waited for (the Child handle
    // is dropped without a wait)
    let pid = unsafe { libc::wait4(child.id() as libc::pid_t, &mut status, 0, &mut usage) };
    let wall_s = t0.elapsed().as_secs_f64();
    assert!(pid > 0, "wait4 failed for {}", case.display());
    assert!(
        libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0,
        "{} {} failed (status {status})",
        bin.display(),
        case.display()
    );
    let secs = |t: libc::timeval| t.tv_sec as f64 + 1e-6 * t.tv_usec as f64;
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("the run writes summary.json"))
            .expect("summary.json is JSON");
    Run {
        cpu_s: secs(usage.ru_utime) + secs(usage.ru_stime),
        wall_s,
        max_rss_kb: usage.ru_maxrss,
        broken: summary["bonds"]["broken"].as_u64(),
    }
}

/// The benchmark's label as a file name.
fn slug(b: &Benchmark) -> String {
    b.label.replace([' ', ',', '(', ')', '.'], "_")
}

/// The case file a benchmark runs: the shipped one, or its variant
/// written under `dir`.
fn case_file(b: &Benchmark, dir: &Path) -> PathBuf {
    let shipped = common::root().join(b.case);
    if b.edits.is_empty() {
        return shipped;
    }
    let mut text = std::fs::read_to_string(&shipped).expect("shipped case");
    for (from, to) in b.edits {
        let lines: Vec<&str> = text.lines().collect();
        let hits = lines.iter().filter(|l| l.trim() == *from).count();
        assert_eq!(hits, 1, "{}: `{from}` must be one line of the case", b.case);
        text = lines
            .iter()
            .map(|&l| if l.trim() == *from { *to } else { l })
            .collect::<Vec<_>>()
            .join("\n");
    }
    let path = dir.join(format!("{}.toml", slug(b)));
    std::fs::write(&path, text).expect("variant case");
    path
}

/// The CPU the runs are on, from `/proc/cpuinfo` (the shared machines of
/// this project change CPU between boots: Zen 1 and Zen 4 EPYCs were both
/// seen under the same name).
fn cpu_description() -> String {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let field = |key: &str| {
        info.lines()
            .find(|l| l.split(':').next().is_some_and(|k| k.trim() == key))
            .and_then(|l| l.split_once(':'))
            .map_or("?".to_string(), |(_, v)| v.trim().to_string())
    };
    let cores = info.lines().filter(|l| l.starts_with("processor")).count();
    let avx512 = field("flags").split_whitespace().any(|f| f == "avx512f");
    format!(
        "{}, family {} model {}, {cores} logical cores, {}",
        field("model name"),
        field("cpu family"),
        field("model"),
        if avx512 { "AVX-512" } else { "no AVX-512" }
    )
}

struct Options {
    reps: usize,
    gauge: Option<PathBuf>,
    only: Option<String>,
    quick: bool,
}

fn options() -> Options {
    let mut o = Options {
        reps: 3,
        gauge: None,
        only: None,
        quick: false,
    };
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--reps" => o.reps = args.next().and_then(|v| v.parse().ok()).expect("--reps N"),
            "--gauge" => o.gauge = Some(args.next().expect("--gauge BIN").into()),
            "--only" => o.only = Some(args.next().expect("--only TEXT")),
            "--quick" => o.quick = true,
            _ => {} // cargo's own (--bench)
        }
    }
    if o.quick {
        o.reps = 1;
    }
    assert!(o.reps >= 1, "--reps must be at least 1");
    o
}

fn main() {
    let o = options();
    let bin = PathBuf::from(env!("CARGO_BIN_EXE_bempd"));
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("paper");
    std::fs::create_dir_all(&dir).expect("scratch folder");
    println!("binary {}; {} run(s) per benchmark", bin.display(), o.reps);
    println!("cpu {}", cpu_description());
    if let Some(g) = &o.gauge {
        println!("gauge {} (run beside each, alternating which goes first)", g.display());
    }
    println!();
    println!(
        "| benchmark | paper CPU s | bempd CPU s (median) | bempd wall s (median) | speedup (CPU) | ≥ {TARGET}× | peak RSS MB | broken |{}",
        if o.gauge.is_some() { " CPU / gauge (median) |" } else { "" }
    );
    println!(
        "|---|---:|---:|---:|---:|---|---:|---:|{}",
        if o.gauge.is_some() { "---:|" } else { "" }
    );
    let mut record = Vec::new();
    for b in BENCHMARKS {
        if o.only.as_deref().is_some_and(|t| !b.label.contains(t)) || (o.quick && b.long) {
            continue;
        }
        let case = case_file(b, &dir);
        // a folder per benchmark: a run into a folder that holds another
        // case's series removes it first (`output::remove_series`), work
        // on files that are not its own (32 MB after Kalthoff–Winkler's
        // full PD); the runs of one benchmark share theirs, as a user
        // rerunning a case does
        let out = dir.join("out").join(slug(b));
        let gauge_out = dir.join("gauge_out").join(slug(b));
        let mut runs = Vec::with_capacity(o.reps);
        let (mut ratios, mut gauge_cpu) = (Vec::new(), Vec::new());
        for rep in 0..o.reps {
            let gauge = |runs: &mut Vec<f64>| {
                if let Some(g) = &o.gauge {
                    runs.push(run_once(g, &case, &gauge_out).cpu_s);
                }
            };
            let mut g = Vec::new();
            if rep % 2 == 0 {
                gauge(&mut g);
            }
            runs.push(run_once(&bin, &case, &out));
            if rep % 2 == 1 {
                gauge(&mut g);
            }
            if let (Some(&gc), Some(r)) = (g.first(), runs.last()) {
                ratios.push(r.cpu_s / gc);
                gauge_cpu.push(gc);
            }
        }
        record.push(serde_json::json!({
            "benchmark": b.label,
            "case": b.case,
            "edits": b.edits,
            "paper_cpu_s": b.paper_cpu_s,
            "runs": runs.iter().map(|r| serde_json::json!({
                "cpu_s": r.cpu_s, "wall_s": r.wall_s, "max_rss_kb": r.max_rss_kb, "broken": r.broken,
            })).collect::<Vec<_>>(),
            "gauge_cpu_s": gauge_cpu,
            "cpu_over_gauge": ratios,
        }));
        let mut cpu: Vec<f64> = runs.iter().map(|r| r.cpu_s).collect();
        let mut wall: Vec<f64> = runs.iter().map(|r| r.wall_s).collect();
        let (cpu_med, wall_med) = (common::median(&mut cpu), common::median(&mut wall));
        let (lo, hi) = (cpu[0], cpu[cpu.len() - 1]);
        let broken: Vec<String> = {
            let mut b: Vec<u64> = runs.iter().filter_map(|r| r.broken).collect();
            b.sort_unstable();
            b.dedup();
            b.iter().map(u64::to_string).collect()
        };
        let rss = runs.iter().map(|r| r.max_rss_kb).max().unwrap_or(0) as f64 / 1024.0;
        let met = if b.paper_cpu_s / hi >= TARGET {
            "yes"
        } else if b.paper_cpu_s / lo >= TARGET {
            "in some runs"
        } else {
            "no"
        };
        let range = |a: f64, c: f64, digits: usize| {
            if runs.len() == 1 {
                format!("{a:.digits$}")
            } else {
                format!("{a:.digits$}–{c:.digits$}")
            }
        };
        print!(
            "| {} | {} | {} ({cpu_med:.3}) | {} ({wall_med:.3}) | {} | {met} | {rss:.0} | {} |",
            b.label,
            b.paper_cpu_s,
            range(lo, hi, 3),
            range(wall[0], wall[wall.len() - 1], 3),
            range(b.paper_cpu_s / hi, b.paper_cpu_s / lo, 0),
            if broken.is_empty() {
                "–".to_string()
            } else {
                broken.join(", ")
            },
        );
        if o.gauge.is_some() {
            print!(" {:.3} |", common::median(&mut ratios));
        }
        println!();
    }
    // every run, for a post-processor (the table above is its summary)
    let json = serde_json::json!({
        "binary": bin.display().to_string(),
        "gauge": o.gauge.as_ref().map(|g| g.display().to_string()),
        "cpu": cpu_description(),
        "target_speedup": TARGET,
        "benchmarks": record,
    });
    let path = dir.join("results.json");
    std::fs::write(&path, serde_json::to_string_pretty(&json).expect("JSON")).expect("results.json");
    println!("\nevery run: {}", path.display());
}
