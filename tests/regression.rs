//! Reruns the short regression cases (tests/reference/manifest.toml) and
//! compares their probe histories with the stored ones, with the manifest's
//! stated tolerances.

use std::path::Path;

use bempd::output::history::History;
use bempd::regress::{compare_histories, read_manifest};
use bempd::run::{run, Prepared, RunOptions};

/// True when the case's free DOFs start with u = v = 0 under F(0) = 0
/// (its loads' time functions and prescribed motion at t = 0).
fn starts_at_rest(prep: &Prepared) -> bool {
    let m = &prep.model;
    let u_p: Vec<f64> = m.dofs.prescribed.iter().map(|p| m.prescribed_value(p, 0.0)).collect();
    let mut f = vec![0.0; prep.system.n()];
    prep.system.load_into(|k| m.time_fns[k].value(0.0), Some(&u_p), &mut f);
    let free_zero = |x: &[f64]| m.dofs.global_of.iter().all(|&g| x[g] == 0.0);
    f.iter().all(|&x| x == 0.0) && free_zero(&m.u0) && free_zero(&m.v0)
}

#[test]
fn short_cases_match_stored_histories() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let manifest = read_manifest(&root.join("tests/reference/manifest.toml")).unwrap();
    assert!(!manifest.cases.is_empty());
    let out = std::env::temp_dir().join(format!("bempd-regression-{}", std::process::id()));
    for entry in &manifest.cases {
        let prep = Prepared::from_file(&root.join(&entry.file)).unwrap();
        let settings = prep.settings(None, None, None, None);
        let report = run(
            &prep,
            settings,
            &RunOptions {
                out: out.join(&prep.case.name),
                quiet: true,
                stop: None,
                dump_matrices: None,
            },
        )
        .unwrap();
        assert!(report.error.is_none(), "{}: {:?}", prep.case.name, report.error);
        // A linear implicit run factors its K* exactly once; a model with a
        // non-diagonal mass (BEM) also factors M once where it evaluates an
        // acceleration afresh: a0 = M⁻¹(F0 − K u0 − C v0), unless the body
        // starts at rest and unloaded (a0 = 0), and at a break step whose
        // bonds reach DOFs off M's diagonal part; a run that breaks bonds
        // refactors K* only where the low-rank rule asks (those steps' bonds
        // go into the new factors), and corrects it once per broken bond
        // otherwise.
        let mass_factorizations = usize::from(
            prep.system.mass_diagonal.is_none()
                && (!starts_at_rest(&prep) || report.summary.bonds.acceleration_evaluations > 0),
        );
        let s = &report.summary.solver;
        assert_eq!(
            s.factorizations,
            1 + mass_factorizations + s.break_refactors,
            "{}",
            prep.case.name
        );
        assert_eq!(
            s.low_rank_updates + s.break_refactored_bonds,
            report.summary.bonds.broken,
            "{}",
            prep.case.name
        );
        let t = &prep.case.time;
        assert_eq!(report.summary.steps, (t.t_end / t.dt).round() as usize);
        let stored = History::read_csv(&root.join(&entry.history)).unwrap();
        let cmp = compare_histories(&report.history, &stored);
        assert!(cmp.structure.is_none(), "{}: {:?}", prep.case.name, cmp.structure);
        assert!(
            cmp.max_rel <= entry.tolerance,
            "{}: max rel. difference {:e} in {} exceeds {:e} ({})",
            prep.case.name,
            cmp.max_rel,
            cmp.column,
            entry.tolerance,
            entry.reason
        );
    }
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn a_perturbed_history_is_detected() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let stored = History::read_csv(&root.join("tests/reference/pd_only_transient_short.csv")).unwrap();
    let mut changed = stored.clone();
    let c = changed.column_index("A.uy").unwrap();
    let w = changed.columns.len();
    let last = changed.len() - 1;
    changed.values[last * w + c] *= 1.0 + 1e-6;
    let cmp = compare_histories(&changed, &stored);
    assert!(cmp.max_rel > 1e-9 && cmp.column == "A.uy", "{cmp:?}");
    let mut short = stored.clone();
    short.t.pop();
    short.values.truncate(short.values.len() - w);
    assert!(compare_histories(&short, &stored).structure.is_some());
}
