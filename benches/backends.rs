//! Benchmark: the sparse direct solvers on the same matrices, in one process
//! (SPEC §6): symbolic analysis, numeric factorization and one solve of the
//! effective matrix K* of every shipped benchmark case (`cases/`, not the
//! `_short` variants; K* = c_M M + c_K K of the case's own integrator and Δt,
//! Rayleigh damping included) and of free PD lattices of 20k, 50k and 100k
//! DOFs (glass, Δx = 1 mm, m = 3, newmark at 40 ns, as the notched plate).
//!
//! Every backend of `bempd::linsolve::new_solver` is tried, for every
//! `Backend` variant but `auto` (which picks one of the others): with the
//! matrix's own kind (Cholesky for the SPD PD-only K*, LU for the coupled
//! ones) and, on SPD matrices, also as a general matrix (LU); a backend that is not built in is skipped with its
//! reason. faer's general solver is tried every way it can go: its sparse
//! LU (`faer-lu`) and its block elimination (`faer-schur`: Cholesky of the
//! PD block, dense LUs of the BEM Schur complement region by region),
//! which the solver itself races on the first factorization of a pattern,
//! and on matrices of at most 300 DOFs its dense LU (`faer-dense`, which
//! the solver takes there); the bytes of both
//! are what their solves stream (below). Times are medians of a few repetitions (fewer for the big
//! matrices). Ratios are to the fastest backend on the same matrix.
//!
//! The bandwidth bound: the single-core streaming read bandwidth is measured
//! first (best of several passes over 256 MiB); the bound of a solve is the
//! time to stream its factors at that rate. The bytes: what the backend
//! says one solve streams (`SolverStats::solve_bytes`: faer's dense LU, 8
//! per entry; its block elimination, L and W twice and the dense LUs once),
//! else nnz(factor) × (8 value + 8 index) when the backend reports nnz,
//! which for faer's supernodal Cholesky is also what one solve streams (it
//! keeps one row-index list per supernode, not per entry, and reads the
//! values of L twice, forward and backward); for a backend that does not report nnz
//! (faer's LU) the heap its numeric factorization holds (the heap a
//! factored solver frees on drop less what an analysed-only one frees:
//! the values of L and U, each read once per solve, plus per-supernode
//! indices and the pivots), shown as nnz ≈ bytes / 8. Factors that fit in
//! the 8 MiB L3 can beat the bound.
//!
//! `cargo bench --bench backends [-- --quick]` (quick: one repetition, no
//! 100k lattice)

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicIsize, Ordering};

use bempd::case::Backend;
use bempd::integrate::effective_matrix;
use bempd::linsolve::dense::{self, FaerDense};
use bempd::linsolve::faer::FaerLu;
use bempd::linsolve::schur::FaerSchur;
use bempd::linsolve::{csc_mul_into, new_solver, LinearSolver, MatrixKind};
use clap::ValueEnum;
use common::{benchmark_cases, case_label, median, pd_lattice, prepared, stream_bandwidth, timed};
use sprs::CsMat;

/// Counts the live heap bytes of the process (to see what a factorization
/// keeps).
struct LiveBytes;

static LIVE: AtomicIsize = AtomicIsize::new(0);

unsafe impl GlobalAlloc for LiveBytes {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LIVE.fetch_add(layout.size() as isize, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        LIVE.fetch_add(layout.size() as isize, Ordering::Relaxed);
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LIVE.fetch_add(new_size as isize - layout.size() as isize, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size() as isize, Ordering::Relaxed);
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: LiveBytes = LiveBytes;

/// One backend on one matrix.
struct Row {
    backend: String,
    /// Stored entries of the factors as the backend reports them (None:
    /// not reported, faer's LU).
    factor_nnz: Option<usize>,
    /// Bytes of the factors (see the module docs): computed from nnz, or
    /// measured on the heap where nnz is not reported.
    factor_bytes: f64,
    analyze_s: f64,
    factor_s: f64,
    solve_s: f64,
    residual: f64,
}

/// Repetitions of analysis and factorization, and of the solve, for n DOFs.
fn reps(n: usize, quick: bool) -> (usize, usize) {
    match (quick, n) {
        (true, _) => (1, 3),
        (false, n) if n < 30_000 => (5, 20),
        _ => (3, 10),
    }
}

/// Builds one solver of an attempt.
type Make = Box<dyn Fn() -> Result<Box<dyn LinearSolver>, String>>;

fn bench(a: &CsMat<f64>, make: &Make, quick: bool) -> Result<Row, String> {
    let n = a.rows();
    let (r_fact, r_solve) = reps(n, quick);
    make()?;
    let mut analyze = Vec::new();
    let mut analysed = Vec::new();
    for _ in 0..r_fact.max(2) {
        let mut s = make()?;
        let (r, t) = timed(|| s.analyze(a));
        r.map_err(|e| e.to_string())?;
        analyze.push(t);
        analysed.push(s);
    }
    analyze.truncate(r_fact);
    let mut s = analysed.pop().expect("two analysed solvers");
    let analysed_only = freed_by(analysed.pop().expect("two analysed solvers"));
    drop(analysed);
    let mut factor = Vec::new();
    for _ in 0..r_fact {
        let (r, t) = timed(|| s.factorize(a));
        r.map_err(|e| e.to_string())?;
        factor.push(t);
    }
    let b: Vec<f64> = (0..n).map(|i| ((i as f64) * 0.618_034).sin()).collect();
    let mut x = b.clone();
    let mut solve = Vec::new();
    for _ in 0..r_solve {
        x.copy_from_slice(&b);
        let (r, t) = timed(|| s.solve_in_place(&mut x));
        r.map_err(|e| e.to_string())?;
        solve.push(t);
    }
    let mut ax = vec![0.0; n];
    csc_mul_into(a, &x, &mut ax);
    let bmax = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let residual = ax.iter().zip(&b).fold(0.0f64, |m, (p, q)| m.max((p - q).abs())) / bmax;
    let (factor_nnz, solve_bytes) = (s.stats().factor_nnz, s.stats().solve_bytes);
    let backend_name = s.name().to_string();
    let held = freed_by(s) - analysed_only;
    let factor_bytes = match (solve_bytes, factor_nnz) {
        (Some(bytes), _) => bytes as f64,
        (None, Some(nnz)) => 16.0 * nnz as f64,
        (None, None) => held.max(0) as f64,
    };
    Ok(Row {
        backend: backend_name,
        factor_nnz,
        factor_bytes,
        analyze_s: median(&mut analyze),
        factor_s: median(&mut factor),
        solve_s: median(&mut solve),
        residual,
    })
}

/// Heap bytes freed by dropping `x` (what it held; thread-local buffers of
/// the dense kernels, which outlive it, are not counted).
fn freed_by<T>(x: T) -> isize {
    let before = LIVE.load(Ordering::SeqCst);
    drop(x);
    before - LIVE.load(Ordering::SeqCst)
}

/// The solvers to try on a matrix of `kind`, each with its backend and
/// kind: every backend with the matrix's kind and, on SPD matrices, as a
/// general matrix; faer's general solver both ways, its sparse LU and its
/// block elimination (`linsolve::schur`, without the race that picks one of
/// them; a matrix it does not apply to gives the LU, whose row is kept once),
/// and on a matrix of at most `dense::MAX_N` (`n`) DOFs its dense LU.
fn attempts(kind: MatrixKind, n: usize) -> Vec<(Backend, MatrixKind, Make)> {
    let kinds: &[MatrixKind] = match kind {
        MatrixKind::Spd => &[MatrixKind::Spd, MatrixKind::General],
        MatrixKind::General => &[MatrixKind::General],
    };
    let mut out: Vec<(Backend, MatrixKind, Make)> = Vec::new();
    // `auto` is one of the others, not a solver of its own
    for &b in Backend::value_variants().iter().filter(|&&b| b != Backend::Auto) {
        for &k in kinds {
            if (b, k) == (Backend::Faer, MatrixKind::General) {
                out.push((
                    b,
                    k,
                    Box::new(|| Ok(Box::new(FaerLu::default()) as Box<dyn LinearSolver>)),
                ));
                out.push((
                    b,
                    k,
                    Box::new(|| Ok(Box::new(FaerSchur::blocks_where_they_apply()) as Box<dyn LinearSolver>)),
                ));
                if n <= dense::MAX_N {
                    out.push((
                        b,
                        k,
                        Box::new(|| Ok(Box::new(FaerDense::default()) as Box<dyn LinearSolver>)),
                    ));
                }
            } else {
                out.push((b, k, Box::new(move || new_solver(b, k).map_err(|e| e.to_string()))));
            }
        }
    }
    out
}

fn header() {
    println!(
        "{:<34} {:>7} {:>9} {:<11} {:>10} {:>9} {:>9} {:>9} {:>7} {:>7} {:>9} {:>8} {:>7} {:>8}",
        "case",
        "n",
        "nnz(K*)",
        "backend",
        "nnz(fact)",
        "analyze s",
        "factor s",
        "solve ms",
        "x fact",
        "x solve",
        "factor MB",
        "bound ms",
        "x bound",
        "resid"
    );
}

/// Benchmarks every backend on one matrix and prints its rows; returns the
/// rows for the summary.
fn bench_matrix(
    label: &str,
    a: &CsMat<f64>,
    kind: MatrixKind,
    read_bw: f64,
    quick: bool,
    skipped: &mut Vec<String>,
) -> Vec<Row> {
    let mut rows: Vec<Row> = Vec::new();
    for (backend, k, make) in attempts(kind, a.rows()) {
        match bench(a, &make, quick) {
            // a backend may serve both kinds with one solver: keep one row
            Ok(r) if rows.iter().any(|o| o.backend == r.backend) => {}
            Ok(r) => rows.push(r),
            Err(e) => {
                // each distinct reason once (a backend not built in fails alike everywhere)
                let msg = format!("{} as {k:?}: {e}", backend.name());
                if !skipped.contains(&msg) {
                    println!("{label:<34} skipped {msg}");
                    skipped.push(msg);
                }
            }
        }
    }
    let best_factor = rows
        .iter()
        .map(|r| r.analyze_s + r.factor_s)
        .fold(f64::INFINITY, f64::min);
    let best_solve = rows.iter().map(|r| r.solve_s).fold(f64::INFINITY, f64::min);
    for r in &rows {
        let bound = r.factor_bytes / read_bw;
        let nnz = match r.factor_nnz {
            Some(nnz) => nnz.to_string(),
            None => format!("~{}", (r.factor_bytes / 8.0).round()),
        };
        println!(
            "{:<34} {:>7} {:>9} {:<11} {:>10} {:>9.4} {:>9.4} {:>9.3} {:>7.2} {:>7.2} {:>9.1} {:>8.3} {:>7.2} {:>8.1e}",
            label,
            a.rows(),
            a.nnz(),
            r.backend,
            nnz,
            r.analyze_s,
            r.factor_s,
            1e3 * r.solve_s,
            (r.analyze_s + r.factor_s) / best_factor,
            r.solve_s / best_solve,
            r.factor_bytes / 1e6,
            1e3 * bound,
            r.solve_s / bound,
            r.residual
        );
    }
    rows
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let (read_bw, triad_bw) = stream_bandwidth(if quick { 3 } else { 7 });
    println!(
        "streaming bandwidth, one core: read {:.2} GB/s, triad {:.2} GB/s (best of several passes over 256 MiB)",
        read_bw / 1e9,
        triad_bw / 1e9
    );
    println!(
        "x fact: (analyze + factor) / fastest; x solve: solve / fastest; bound: factor bytes / read bandwidth; x bound: solve / bound; resid: |A x - b|inf / |b|inf"
    );
    println!("factor MB: 16 B x nnz(fact) (one LL^T solve reads the values of L twice); with ~: nnz not reported by the backend, MB = heap held by its numeric factorization (L and U values, each read once), nnz ~ MB / 8 B");
    header();
    // the shipped cases: K* with their own integrator and step; cases that
    // share a discretization and step (harmonic / transient) share a K*
    let mut seen: Vec<(String, CsMat<f64>)> = Vec::new();
    let mut skipped = Vec::new();
    for path in benchmark_cases() {
        let label = case_label(&path);
        let rel = path.strip_prefix(common::root()).expect("under the root");
        let prep = prepared(rel.to_str().expect("utf-8 path"));
        let t = &prep.case.time;
        let Some(c) = effective_matrix(t.integrator, t) else {
            println!("{label:<34} skipped: {} is explicit (no K*)", t.integrator);
            continue;
        };
        let a = prep.system.combination(c);
        if let Some((other, _)) = seen.iter().find(|(_, b)| same(b, &a)) {
            println!("{label:<34} same K* as {other}");
            continue;
        }
        bench_matrix(&label, &a, prep.system.kind(), read_bw, quick, &mut skipped);
        seen.push((label, a));
    }
    drop(seen);
    let sizes: &[usize] = if quick { &[100, 158] } else { &[100, 158, 224] };
    for &nodes in sizes {
        let prep = pd_lattice(nodes);
        let t = &prep.case.time;
        let c = effective_matrix(t.integrator, t).expect("newmark is implicit");
        let a = prep.system.combination(c);
        let label = format!("lattice {nodes}x{nodes} ({} bonds)", prep.model.bonds.len());
        bench_matrix(&label, &a, prep.system.kind(), read_bw, quick, &mut skipped);
    }
    // the bandwidth again: on a shared machine it moves with the neighbours' load
    let (read_end, triad_end) = stream_bandwidth(if quick { 3 } else { 7 });
    println!(
        "streaming bandwidth at the end: read {:.2} GB/s, triad {:.2} GB/s (the bounds above use the first read figure)",
        read_end / 1e9,
        triad_end / 1e9
    );
}

fn same(a: &CsMat<f64>, b: &CsMat<f64>) -> bool {
    a.shape() == b.shape()
        && a.indptr().raw_storage() == b.indptr().raw_storage()
        && a.indices() == b.indices()
        && a.data() == b.data()
}
