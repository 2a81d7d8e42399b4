//! Helpers shared by the benchmarks (`mod common;` in each): the shipped
//! cases, generated PD lattices, medians and timers. Each benchmark uses a
//! subset, hence the `dead_code` allowance.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::time::Instant;

use bempd::case::Case;
use bempd::run::Prepared;

/// The repository root.
pub fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The shipped benchmark cases (`cases/*/*.toml` without the `_short` CI
/// variants), sorted.
pub fn benchmark_cases() -> Vec<PathBuf> {
    let mut out = Vec::new();
    for dir in std::fs::read_dir(root().join("cases")).expect("cases/") {
        let dir = dir.expect("entry").path();
        if !dir.is_dir() {
            continue;
        }
        for f in std::fs::read_dir(&dir).expect("case folder") {
            let p = f.expect("entry").path();
            let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or("");
            if p.extension().is_some_and(|e| e == "toml") && !stem.ends_with("_short") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// `folder/name` of a case path, for tables.
pub fn case_label(p: &Path) -> String {
    let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or("?");
    let dir = p
        .parent()
        .and_then(|d| d.file_name())
        .and_then(|s| s.to_str())
        .unwrap_or("?");
    format!("{dir}/{stem}")
}

/// A shipped case, prepared (model and assembly).
pub fn prepared(rel: &str) -> Prepared {
    Prepared::from_file(&root().join(rel)).expect("case")
}

/// A free PD square of `nodes × nodes` cell-centred nodes (2 DOFs each, no
/// boundary condition: K is singular, K* = c_M M + c_K K is SPD), horizon
/// 3Δx (28 neighbours per interior node), glass and the time step of the
/// notched plate (SPEC §4.2: newmark, Δt = 40 ns, Δx = 1 mm).
pub fn pd_lattice(nodes: usize) -> Prepared {
    let side = 1e-3 * nodes as f64;
    let text = format!(
        r#"
name = "lattice_{nodes}"
[material]
young = 65.0e9
poisson = 0.3333333333333333
density = 2235.0
plane = "stress"

[[region]]
kind = "pd"
min = [0.0, 0.0]
max = [{side}, {side}]
spacing = 0.001
horizon_factor = 3.0

[[load]]
segment = [[0.0, {side}], [{side}, {side}]]
traction = [0.0, 1.0e6]

[[probe]]
name = "c"
at = [{half}, {half}]

[time]
integrator = "newmark"
dt = 4.0e-8
t_end = 4.0e-6
"#,
        half = 0.5 * side
    );
    Prepared::new(Case::from_toml_str(&text).expect("lattice case")).expect("lattice model")
}

/// Median of a non-empty sample.
pub fn median(xs: &mut [f64]) -> f64 {
    assert!(!xs.is_empty(), "median of nothing");
    xs.sort_by(|a, b| a.total_cmp(b));
    let m = xs.len() / 2;
    if xs.len() % 2 == 1 {
        xs[m]
    } else {
        0.5 * (xs[m - 1] + xs[m])
    }
}

/// Runs `f`, returning its result and wall time in s.
pub fn timed<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let t0 = Instant::now();
    let r = f();
    (r, t0.elapsed().as_secs_f64())
}

/// Streaming memory bandwidth of one core, bytes/s: the best of `reps`
/// passes of (read) a sum over 256 MiB of f64 and (triad) `a = b + s c`
/// over three 128 MiB arrays (both far beyond the caches). The sum keeps
/// 16 partial sums (four 4-wide vectors), so it is not bound by the
/// latency of the additions. The triad counts 3 × 8 bytes per element (no
/// write-allocate traffic).
pub fn stream_bandwidth(reps: usize) -> (f64, f64) {
    let n = 32 << 20; // 32 Mi doubles = 256 MiB
    let x: Vec<f64> = (0..n).map(|i| (i % 7) as f64).collect();
    let mut best_read = 0.0f64;
    for _ in 0..reps {
        let (s, t) = timed(|| {
            let mut acc = [0.0f64; 16];
            for c in x.chunks_exact(16) {
                for (a, v) in acc.iter_mut().zip(c) {
                    *a += v;
                }
            }
            acc.iter().sum::<f64>()
        });
        std::hint::black_box(s);
        best_read = best_read.max(8.0 * n as f64 / t);
    }
    drop(x);
    let m = 16 << 20; // 16 Mi doubles = 128 MiB per array
    let b: Vec<f64> = (0..m).map(|i| i as f64).collect();
    let c: Vec<f64> = (0..m).map(|i| (m - i) as f64).collect();
    let mut a = vec![0.0f64; m];
    let mut best_triad = 0.0f64;
    for _ in 0..reps {
        let ((), t) = timed(|| {
            for ((ai, bi), ci) in a.iter_mut().zip(&b).zip(&c) {
                *ai = bi + 0.5 * ci;
            }
        });
        std::hint::black_box(&a);
        best_triad = best_triad.max(24.0 * m as f64 / t);
    }
    (best_read, best_triad)
}
