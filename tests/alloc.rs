//! The time-step loop allocates nothing after the first step (faer's
//! "hot kernels take preallocated workspaces"; STYLE.md).
//!
//! A counting global allocator counts every `alloc`, `alloc_zeroed` and
//! `realloc` of the process while a window is open. For each case and each
//! of the seven integrators the test builds a [`Simulation`], takes one
//! step, then counts the allocations of the next [`STEPS`] calls of
//! [`Simulation::advance`] and asserts zero. `advance` is the whole step of
//! the library's time loop: the load F(t_{n+1}) (time functions, prescribed
//! displacements), the integrator's predict / effective right-hand side /
//! solve with the factored K* (or the mass solve of an explicit scheme) /
//! correct, the external-work and damping-work increments, the divergence
//! check and the bond-break check. With damping, the Newmark schemes
//! multiply C once a step (the fused damping product, asserted taken): on a
//! diagonal M and the CSC of a symmetric K (`pd_only_driven_damped`) and on
//! the row-major K with dense BEM blocks (`two_sub_transient_short`, whose
//! Newmark schemes carry their products of M and K from step to step); on
//! the BEM-PD notched plate (modified Newmark) the products of M's and
//! K_B's dense blocks are carried from step to step (asserted taken). It does not cover what `run::run` does in
//! its observer between steps (history rows, VTU fields, the progress bar,
//! checkpoints), which grows the history and writes files by design.
//!
//! Fracture: the notched-plate case breaks its first bond after about
//! 7 µs (175 steps); the counted steps end at 2 µs and the test asserts that
//! no bond broke in them. A step that breaks bonds may allocate (the
//! Woodbury columns and the capacitance matrix grow with each broken bond).
//!
//! The same for the solves of faer's block elimination of a coupled K*
//! (`linsolve::schur`), which a run takes where it solves faster than the
//! sparse LU (on a synthetic coupled matrix, so that the path is sure to
//! be taken).
//!
//! One test function: the counter is process-wide, so no other test may run
//! in this binary at the same time.

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use bempd::case::Case;
use bempd::integrate::{Damping, Method};
use bempd::linsolve::schur::FaerSchur;
use bempd::linsolve::LinearSolver;
use bempd::run::Prepared;
use bempd::simulation::{mass_solver, stable_step, Simulation};

struct Counting;

static COUNTING: AtomicBool = AtomicBool::new(false);
static ALLOCS: AtomicUsize = AtomicUsize::new(0);
static BYTES: AtomicUsize = AtomicUsize::new(0);

impl Counting {
    fn count(size: usize) {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
            BYTES.fetch_add(size, Ordering::Relaxed);
        }
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        Self::count(layout.size());
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        Self::count(layout.size());
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        Self::count(new_size);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Steps counted after the first one.
const STEPS: usize = 20;

/// (allocations, bytes) made by `f`.
fn allocations(f: impl FnOnce()) -> (usize, usize) {
    ALLOCS.store(0, Ordering::SeqCst);
    BYTES.store(0, Ordering::SeqCst);
    COUNTING.store(true, Ordering::SeqCst);
    f();
    COUNTING.store(false, Ordering::SeqCst);
    (ALLOCS.load(Ordering::SeqCst), BYTES.load(Ordering::SeqCst))
}

fn case_text(rel: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)).expect("case file")
}

/// The cases: what each exercises in the step.
fn cases() -> Vec<(&'static str, String)> {
    let pd = case_text("cases/cantilever/pd_only_transient_short.toml");
    // the same plate with part of its bottom edge pulled down by a prescribed velocity
    // (non-zero Dirichlet values: the K_fp u_p term of F) with Rayleigh
    // damping on a diagonal mass
    let pd_driven = pd
        .replace(
            "[[load]]",
            "[[bc]]\nsegment = [[30.0, -6.0], [38.0, -6.0]]\nfix = [\"uy\"]\npd_layer = \"inside\"\nkind = \"velocity\"\nvalue = [0.0, -0.01]\ntime = { kind = \"ramp\", t0 = 0.0, t1 = 0.1 }\n\n[[load]]",
        )
        .replace("t_end = 0.5", "t_end = 0.5\nrayleigh_alpha = 0.5\nrayleigh_beta = 1.0e-5");
    vec![
        // PD only: SPD K* (faer LLT), lumped mass
        ("pd_only_transient_short", pd),
        ("pd_only_driven_damped", pd_driven),
        // BEM | PD: unsymmetric K* (faer LU), factored M, Rayleigh damping
        (
            "two_sub_transient_short",
            case_text("cases/cantilever/two_sub_transient_short.toml"),
        ),
        // fracture on: the bond-break check runs every step
        ("pd_12mpa_short", case_text("cases/notched_plate/pd_12mpa_short.toml")),
    ]
}

#[test]
fn steps_after_the_first_allocate_nothing() {
    // the counter sees an allocation made in the window
    let (n, bytes) = allocations(|| {
        std::hint::black_box(vec![0u8; 100]);
    });
    assert_eq!((n, bytes), (1, 100));
    let mut failures = Vec::new();
    for (name, text) in cases() {
        let prep = Prepared::new(Case::from_toml_str(&text).expect("case")).expect("model");
        let fracture = prep.model.bonds.breakable();
        for method in Method::ALL {
            let mut settings = prep.settings(Some(method), None, None, None);
            if method.is_explicit() {
                let mut mass = mass_solver(&prep.system, settings.backend, prep.system.kind(), false).expect("mass");
                let st = stable_step(&prep.system, &mut mass).expect("stable step");
                let limit = st.dt_damped(Damping::of(&settings.time));
                settings.time.dt = settings.time.dt.min(0.9 * limit);
            }
            let dt = settings.time.dt;
            let mut sim = Simulation::new(&prep.model, &prep.system, settings).expect("simulation");
            let (n_first, _) = allocations(|| sim.advance().expect("first step"));
            let products = sim.damping_products();
            let (n, bytes) = allocations(|| {
                for _ in 0..STEPS {
                    sim.advance().expect("step");
                }
            });
            let damped = !Damping::of(&sim.settings().time).is_zero();
            if damped && matches!(method, Method::Newmark | Method::NewmarkModified) {
                // the counted steps took the fused damping product
                assert_eq!(sim.damping_products() - products, STEPS, "{name} {method}");
            }
            if fracture {
                assert_eq!(
                    sim.broken_bonds(),
                    0,
                    "{name} {method}: a bond broke in the counted steps"
                );
            }
            println!(
                "{name:<26} {:<18} dt {dt:.3e} s: {n} allocations ({bytes} bytes) in steps 2..={} (step 1: {n_first})",
                method.name(),
                STEPS + 1
            );
            if n > 0 {
                failures.push(format!("{name} {method}: {n} allocations ({bytes} bytes)"));
            }
        }
    }
    // the BEM-PD notched plate (C = β_B K_B, factored M with dense blocks):
    // Newmark carries the blocks' products from step to step (asserted
    // taken), with one pass over K_B a step; modified Newmark only (the
    // other schemes multiply as in the cases above)
    let prep =
        Prepared::new(Case::from_toml_str(&case_text("cases/notched_plate/bem_pd_0.2mpa_short.toml")).expect("case"))
            .expect("model");
    let mut sim =
        Simulation::new(&prep.model, &prep.system, prep.settings(None, None, None, None)).expect("simulation");
    assert!(
        sim.tracks_products(),
        "the notched plate's BEM-PD run carries its products"
    );
    sim.advance().expect("first step");
    let (n, bytes) = allocations(|| {
        for _ in 0..STEPS {
            sim.advance().expect("step");
        }
    });
    println!("bem_pd_0.2mpa_short        newmark-modified, carried products: {n} allocations ({bytes} bytes)");
    if n > 0 {
        failures.push(format!(
            "bem_pd_0.2mpa_short (carried products): {n} allocations ({bytes} bytes)"
        ));
    }
    // faer's block elimination of a coupled K* (taken when it solves faster
    // than the sparse LU, which the cases above may or may not hit): its
    // solves after the first allocate nothing either. A chain of 200 DOFs
    // (SPD tridiagonal) with a dense unsymmetric block on its first 20: DOF
    // 19 is the interface, 0..=18 a region off it (`linsolve::regions`).
    let n = 200;
    let mut tri = sprs::TriMat::new((n, n));
    for i in 0..n {
        tri.add_triplet(i, i, 4.0);
        if i + 1 < n {
            tri.add_triplet(i, i + 1, -1.0);
            tri.add_triplet(i + 1, i, -1.0);
        }
    }
    for i in 0..20 {
        for j in 0..20 {
            tri.add_triplet(i, j, 0.1 * (1.3 * i as f64 + 0.7 * j as f64).sin());
        }
    }
    let a: sprs::CsMat<f64> = tri.to_csc();
    let mut s = FaerSchur::blocks_where_they_apply();
    s.factorize(&a).expect("block factorization");
    assert!(s.uses_blocks());
    let mut x: Vec<f64> = (0..n).map(|i| (i as f64).sin()).collect();
    s.solve_in_place(&mut x).expect("first solve");
    let (k, bytes) = allocations(|| {
        for _ in 0..STEPS {
            s.solve_in_place(&mut x).expect("solve");
        }
    });
    println!(
        "faer-schur solves: {k} allocations ({bytes} bytes) in solves 2..={}",
        STEPS + 1
    );
    if k > 0 {
        failures.push(format!("faer-schur solve: {k} allocations ({bytes} bytes)"));
    }
    assert!(failures.is_empty(), "steps allocate:\n{}", failures.join("\n"));
}
