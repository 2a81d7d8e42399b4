//! Tests of what only the SuiteSparse backends do; the solver tests every
//! backend passes are in `linsolve/mod.rs` and `linsolve/lowrank.rs`.

use super::*;
use crate::linsolve::lowrank::tests::{broken, fresh_solve, rel_diff, rhs, system};
use crate::linsolve::{LinearSolver, MatrixKind};

/// Compiles a C program against the installed headers that prints the
/// offsets and sizes the hand-written structs of `ffi` rely on, and
/// compares them with Rust's. Needs a C compiler (`cc`, there wherever
/// Rust links) and `libsuitesparse-dev`.
#[test]
fn layout_matches_the_c_headers() {
    use std::mem::{offset_of, size_of};
    let fields: Vec<(&str, usize)> = vec![
        ("sizeof(cholmod_common)", size_of::<ffi::cholmod_common>()),
        (
            "offsetof(cholmod_common, supernodal)",
            offset_of!(ffi::cholmod_common, supernodal),
        ),
        (
            "offsetof(cholmod_common, print)",
            offset_of!(ffi::cholmod_common, print),
        ),
        (
            "offsetof(cholmod_common, error_handler)",
            offset_of!(ffi::cholmod_common, error_handler),
        ),
        (
            "offsetof(cholmod_common, method)",
            offset_of!(ffi::cholmod_common, method),
        ),
        (
            "offsetof(cholmod_common, postorder)",
            offset_of!(ffi::cholmod_common, postorder),
        ),
        (
            "offsetof(cholmod_common, itype)",
            offset_of!(ffi::cholmod_common, itype),
        ),
        (
            "offsetof(cholmod_common, status)",
            offset_of!(ffi::cholmod_common, status),
        ),
        (
            "offsetof(cholmod_common, maxrank)",
            offset_of!(ffi::cholmod_common, maxrank),
        ),
        (
            "offsetof(cholmod_common, blas_ok)",
            offset_of!(ffi::cholmod_common, blas_ok),
        ),
        ("sizeof(cholmod_sparse)", size_of::<ffi::cholmod_sparse>()),
        (
            "offsetof(cholmod_sparse, stype)",
            offset_of!(ffi::cholmod_sparse, stype),
        ),
        (
            "offsetof(cholmod_sparse, packed)",
            offset_of!(ffi::cholmod_sparse, packed),
        ),
        ("sizeof(cholmod_dense)", size_of::<ffi::cholmod_dense>()),
        ("offsetof(cholmod_dense, x)", offset_of!(ffi::cholmod_dense, x)),
        ("offsetof(cholmod_dense, dtype)", offset_of!(ffi::cholmod_dense, dtype)),
        ("sizeof(cholmod_factor)", size_of::<ffi::cholmod_factor>()),
        (
            "offsetof(cholmod_factor, minor)",
            offset_of!(ffi::cholmod_factor, minor),
        ),
        ("offsetof(cholmod_factor, Perm)", offset_of!(ffi::cholmod_factor, Perm)),
        (
            "offsetof(cholmod_factor, nzmax)",
            offset_of!(ffi::cholmod_factor, nzmax),
        ),
        (
            "offsetof(cholmod_factor, xsize)",
            offset_of!(ffi::cholmod_factor, xsize),
        ),
        (
            "offsetof(cholmod_factor, is_super)",
            offset_of!(ffi::cholmod_factor, is_super),
        ),
        (
            "offsetof(cholmod_factor, useGPU)",
            offset_of!(ffi::cholmod_factor, useGPU),
        ),
        ("UMFPACK_CONTROL", ffi::UMFPACK_CONTROL),
        ("UMFPACK_INFO", ffi::UMFPACK_INFO),
        ("UMFPACK_IRSTEP", ffi::UMFPACK_IRSTEP),
        ("UMFPACK_PRL", ffi::UMFPACK_PRL),
        ("UMFPACK_A", ffi::UMFPACK_A as usize),
        ("CHOLMOD_A", ffi::CHOLMOD_A as usize),
        ("CHOLMOD_LONG", ffi::CHOLMOD_LONG as usize),
        ("CHOLMOD_REAL", ffi::CHOLMOD_REAL as usize),
        ("CHOLMOD_DOUBLE", ffi::CHOLMOD_DOUBLE as usize),
        ("CHOLMOD_NOT_POSDEF", ffi::CHOLMOD_NOT_POSDEF as usize),
        ("sizeof(SuiteSparse_long)", size_of::<ffi::SsLong>()),
    ];
    let dir = std::env::temp_dir().join(format!("bempd-ffi-layout-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut c = String::from(
        "#include <stdio.h>\n#include <stddef.h>\n#include <cholmod.h>\n#include <umfpack.h>\nint main(void) {\n",
    );
    for (expr, _) in &fields {
        c += &format!("    printf(\"%zu\\n\", (size_t)({expr}));\n");
    }
    c += "    return 0;\n}\n";
    std::fs::write(dir.join("layout.c"), c).unwrap();
    let exe = dir.join("layout");
    let cc = std::process::Command::new("cc")
        .args(["-I/usr/include/suitesparse", "-o"])
        .arg(&exe)
        .arg(dir.join("layout.c"))
        .output()
        .expect("a C compiler (cc)");
    assert!(cc.status.success(), "{}", String::from_utf8_lossy(&cc.stderr));
    let out = std::process::Command::new(&exe).output().unwrap();
    let values: Vec<usize> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| l.parse().unwrap())
        .collect();
    for ((expr, rust), c) in fields.iter().zip(&values) {
        assert_eq!(rust, c, "{expr}: Rust {rust}, C {c}");
    }
    assert_eq!(values.len(), fields.len());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The columns of the bonds broken in one step, as `add_rank_ones` gets them.
fn terms<'a>(bonds: &'a [(Vec<(usize, f64)>, f64)], picked: &[usize]) -> Vec<(&'a [(usize, f64)], f64)> {
    picked.iter().map(|&k| (bonds[k].0.as_slice(), bonds[k].1)).collect()
}

#[test]
fn cholmod_updown_equals_a_fresh_factorization_and_refactors_supernodal() {
    let (n, bonds, assemble) = system(0.0);
    let b = rhs(n);
    let mut intact = vec![true; bonds.len()];
    let mut s = CholmodCholesky::new().unwrap();
    s.factorize(&assemble(&intact)).unwrap();
    assert!(
        s.analysed_supernodal(),
        "the test system should get a supernodal factor"
    );
    assert!(s.is_supernodal());
    // a real reordering, so that an unpermuted update would be wrong
    let moved = s
        .inverse_permutation()
        .iter()
        .enumerate()
        .filter(|&(i, &k)| i != k)
        .count();
    assert!(moved > n / 2, "{moved} of {n} rows moved");
    let picked = broken(bonds.len(), 40);
    // two steps of 20 broken bonds each, as one rank-20 downdate each
    for step in picked.chunks(20) {
        s.updown(&terms(&bonds, step)).unwrap();
        for &k in step {
            intact[k] = false;
        }
        let mut x = b.clone();
        s.solve_in_place(&mut x).unwrap();
        let d = rel_diff(&x, &fresh_solve(MatrixKind::Spd, &assemble(&intact), &b));
        // Both backward-stable solves of a matrix with cond ~1e2: ~1e-14.
        assert!(d < 1e-10, "after updown: {d:e}");
    }
    // updown leaves a simplicial LDLᵀ factor ...
    assert!(!s.is_supernodal());
    // ... and a refactor starts again from the supernodal analysis
    s.factorize(&assemble(&intact)).unwrap();
    assert!(s.is_supernodal());
    let mut x = b.clone();
    s.solve_in_place(&mut x).unwrap();
    assert!(rel_diff(&x, &fresh_solve(MatrixKind::Spd, &assemble(&intact), &b)) < 1e-10);
    let st = s.stats();
    assert_eq!((st.symbolic_analyses, st.factorizations), (1, 2));
}

#[test]
fn cholmod_update_with_a_negative_coefficient_adds_stiffness() {
    // −d u uᵀ with d < 0 is an update: breaking then restoring bonds
    // gives the intact solution back.
    let (n, bonds, assemble) = system(0.0);
    let b = rhs(n);
    let intact = vec![true; bonds.len()];
    let mut s = CholmodCholesky::new().unwrap();
    s.factorize(&assemble(&intact)).unwrap();
    let picked = broken(bonds.len(), 10);
    let down = terms(&bonds, &picked);
    let up: Vec<_> = down.iter().map(|&(u, d)| (u, -d)).collect();
    s.updown(&down).unwrap();
    s.updown(&up).unwrap();
    let mut x = b.clone();
    s.solve_in_place(&mut x).unwrap();
    let d = rel_diff(&x, &fresh_solve(MatrixKind::Spd, &assemble(&intact), &b));
    assert!(d < 1e-10, "{d:e}");
}

#[test]
fn umfpack_refinement_gives_the_same_solution() {
    let (n, bonds, assemble) = system(0.2);
    let a = assemble(&vec![true; bonds.len()]);
    let b = rhs(n);
    let want = fresh_solve(MatrixKind::General, &a, &b);
    for steps in [0, 2] {
        let mut s = UmfpackLu::new(steps);
        s.factorize(&a).unwrap();
        let mut x = b.clone();
        s.solve_in_place(&mut x).unwrap();
        assert!(rel_diff(&x, &want) < 1e-12, "{steps} steps");
    }
}

#[test]
fn umfpack_refuses_a_singular_matrix_and_reports_its_factor_size() {
    let (_, bonds, assemble) = system(0.2);
    let mut a = assemble(&vec![true; bonds.len()]);
    let mut s = UmfpackLu::new(0);
    s.factorize(&a).unwrap();
    assert!(
        s.stats().factor_nnz.unwrap() >= a.nnz(),
        "L + U hold at least A's entries"
    );
    a.data_mut().iter_mut().for_each(|v| *v = 0.0);
    let err = s.factorize(&a).unwrap_err();
    assert!(err.to_string().contains("singular"), "{err}");
    assert!(
        s.solve_in_place(&mut rhs(a.rows())).is_err(),
        "no factors after a failure"
    );
}

#[test]
fn cholmod_reports_its_factor_size() {
    let (_, bonds, assemble) = system(0.0);
    let a = assemble(&vec![true; bonds.len()]);
    let mut s = CholmodCholesky::new().unwrap();
    s.factorize(&a).unwrap();
    // L holds at least the lower triangle of A
    assert!(s.stats().factor_nnz.unwrap() >= (a.nnz() + a.rows()) / 2);
}

#[test]
fn dropping_solvers_frees_their_memory() {
    // Not a leak detector: builds, uses and drops many solvers so that a
    // double free or use after free in Drop would show (and valgrind/ASan
    // runs have something to look at).
    let (n, bonds, assemble) = system(0.0);
    let a = assemble(&vec![true; bonds.len()]);
    for _ in 0..20 {
        let mut c = CholmodCholesky::new().unwrap();
        c.factorize(&a).unwrap();
        c.updown(&terms(&bonds, &[0, 5])).unwrap();
        c.factorize(&a).unwrap();
        let mut x = rhs(n);
        c.solve_many_in_place(&mut [x.clone(), x.clone()].concat(), 2).unwrap();
        c.solve_in_place(&mut x).unwrap();
        let mut u = UmfpackLu::new(1);
        u.factorize(&a).unwrap();
        u.solve_in_place(&mut x).unwrap();
        u.factorize(&a).unwrap();
    }
    // an unused solver drops cleanly too
    drop(CholmodCholesky::new().unwrap());
    drop(UmfpackLu::new(0));
}
