//! Drives the real binary (`CARGO_BIN_EXE_bempd`): every subcommand on the
//! short cantilever case, and the bad-input contract of SPEC §7 (one-line
//! error naming the key, exit code 2, no output folder).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bempd(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bempd"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("binary runs")
}

/// Runs the binary and asserts that it succeeded (stderr shown otherwise).
fn bempd_ok(args: &[&str]) -> Output {
    let o = bempd(args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    o
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("bempd-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

const SHORT: &str = "cases/cantilever/pd_only_transient_short.toml";

fn read_json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

#[test]
fn run_writes_every_output() {
    let out = scratch("run");
    // a field file of an earlier, longer run in the same folder goes
    std::fs::create_dir_all(out.join("fields")).unwrap();
    std::fs::write(out.join("fields/field_000900.vtu"), "stale").unwrap();
    bempd_ok(&[
        "run",
        SHORT,
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--t-end",
        "0.05",
    ]);
    let s = read_json(&out.join("summary.json"));
    for key in [
        "case",
        "integrator",
        "dt",
        "t_end",
        "steps",
        "nodes",
        "dofs",
        "bonds",
        "solver",
        "timing_s",
        "probes",
        "energy",
        "crack",
    ] {
        assert!(s.get(key).is_some(), "summary.json lacks {key}");
    }
    assert_eq!(s["steps"], 100);
    assert_eq!(s["integrator"], "newmark-modified");
    assert_eq!(s["solver"]["factorizations"], 1);
    assert_eq!(s["nodes"]["pd"], 400);
    let hist = std::fs::read_to_string(out.join("history.csv")).unwrap();
    assert!(hist.starts_with("t,A.ux,A.uy,B.ux,B.uy\n"));
    assert_eq!(hist.lines().count(), 1 + 101);
    let pvd = std::fs::read_to_string(out.join("fields.pvd")).unwrap();
    assert!(pvd.contains("fields/field_000000.vtu") && pvd.contains("fields/field_000100.vtu"));
    assert!(out.join("fields/field_000100.vtu").exists());
    assert!(
        !out.join("fields/field_000900.vtu").exists(),
        "the earlier run's field file is left"
    );
    let png = std::fs::read(out.join("plots/history.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn cli_overrides_reach_the_run() {
    let out = scratch("override");
    bempd_ok(&[
        "run",
        SHORT,
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--integrator",
        "houbolt",
        "--dt",
        "1e-3",
        "--t-end",
        "0.02",
    ]);
    let s = read_json(&out.join("summary.json"));
    assert_eq!(s["integrator"], "houbolt");
    assert_eq!(s["dt"], 1e-3);
    assert_eq!(s["steps"], 20);
    // Houbolt's Newmark starter shares its K*: still one factorization.
    assert_eq!(s["solver"]["factorizations"], 1);
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn check_prints_the_discretization() {
    let o = bempd(&["check", SHORT]);
    assert!(o.status.success());
    let text = String::from_utf8(o.stdout).unwrap();
    assert!(text.contains("400 nodes"), "{text}");
    assert!(text.contains("dofs: 800 free"), "{text}");
    assert!(text.contains("explicit stable step"), "{text}");
}

#[test]
fn static_and_modes() {
    let out = scratch("static");
    bempd_ok(&["static", SHORT, "--out", out.to_str().unwrap(), "--quiet"]);
    let s = read_json(&out.join("static.json"));
    let probes = s["probes"].as_array().unwrap();
    assert_eq!(probes[0]["name"], "A");
    let uy = probes[0]["uy"].as_f64().unwrap();
    // Timoshenko's tip deflection is -8.90e-3 m (SPEC §5); the coarse
    // 1.2 m lattice is softer still. Only the sign and order are checked here.
    assert!(uy < -8e-3 && uy > -1.2e-2, "{uy}");
    assert!(out.join("static.vtu").exists());
    bempd_ok(&[
        "modes",
        SHORT,
        "--count",
        "3",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    let m = read_json(&out.join("modes.json"));
    let w: Vec<f64> = m["omega"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(w.len(), 3);
    assert!(w[0] > 20.0 && w[0] < 30.0 && w[0] < w[1] && w[1] < w[2], "{w:?}");
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn compare_runs_explicit_schemes_at_their_stable_step() {
    let out = scratch("compare");
    bempd_ok(&[
        "compare",
        SHORT,
        "--integrators",
        "newmark,cdm,verlet",
        "--t-end",
        "0.01",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    let csv = std::fs::read_to_string(out.join("compare.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 4, "{csv}");
    assert_eq!(
        &rows[0][..6],
        ["integrator", "status", "dt", "steps", "wall_s", "factorizations"]
    );
    assert_eq!(rows[1][0], "newmark");
    assert_eq!(rows[1][2].parse::<f64>().unwrap(), 5e-4);
    let dt_cdm: f64 = rows[2][2].parse().unwrap();
    // The case's 5e-4 s is above the explicit limit (~2.8e-4 s on this
    // lattice), so cdm runs at 0.9x its stable step and needs no factorization.
    assert!(dt_cdm < 5e-4, "{dt_cdm}");
    assert_eq!(rows[2][5], "0");
    assert!(out.join("compare.png").exists());
    assert!(out.join("cdm/history.csv").exists());
    std::fs::remove_dir_all(&out).unwrap();
}

/// The text of `case` with one substitution applied.
fn mutated_case(case: &str, from: &str, to: &str) -> String {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(case)).unwrap();
    assert!(text.contains(from), "{from}");
    text.replacen(from, to, 1)
}

/// The short PD case with one substitution applied.
fn mutated(from: &str, to: &str) -> String {
    mutated_case(SHORT, from, to)
}

/// Asserts a refusal: exit code 2 and one line `error: <key>...` on stderr,
/// which is returned for further checks.
fn assert_input_error(o: &Output, key: &str, name: &str) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(2), "{name}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{name}: not one line: {err}");
    assert!(err.starts_with(&format!("error: {key}")), "{name}: {err}");
    err
}

fn assert_refused(name: &str, case_text: &str, extra: &[&str], key: &str) {
    let dir = scratch(name);
    std::fs::create_dir_all(&dir).unwrap();
    let case = dir.join("case.toml");
    std::fs::write(&case, case_text).unwrap();
    let out = dir.join("out");
    let mut args = vec!["run", case.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"];
    args.extend_from_slice(extra);
    let o = bempd(&args);
    assert_input_error(&o, key, name);
    assert!(!out.exists(), "{name}: output folder was created");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_input_is_refused_with_the_key() {
    let cases: &[(&str, String, &[&str], &str)] = &[
        (
            "unknown-key",
            mutated("[material]", "[material]\ncolour = \"red\""),
            &[],
            "material",
        ),
        (
            "precrack-without-fracture-energy",
            mutated(
                "[time]",
                "[fracture]\nprecracks = [[[0.0, 0.0], [10.0, 0.0]]]\n\n[time]",
            ),
            &[],
            "fracture: pre-cracks and no-fail zones need material.fracture_energy",
        ),
        (
            "no-fail-zone-inside-out",
            mutated(
                "[time]",
                "[fracture]\nno_fail = [{ min = [5.0, 1.0], max = [4.0, 2.0] }]\n\n[time]",
            )
            .replace("density = 1.0", "density = 1.0\nfracture_energy = 100.0"),
            &[],
            "fracture.no_fail[0].max",
        ),
        (
            "zero-max-rank",
            mutated("[time]", "[solver]\nmax_rank = 0\n\n[time]"),
            &[],
            "solver.max_rank",
        ),
        (
            "negative-spacing",
            mutated("spacing = 1.2", "spacing = -3"),
            &[],
            "region[0].spacing: must be > 0, got -3",
        ),
        (
            "poisson",
            mutated("poisson = 0.3", "poisson = 0.6"),
            &[],
            "material.poisson",
        ),
        ("young", mutated("young = 3.0e7", "young = 0.0"), &[], "material.young"),
        (
            "lattice-fit",
            mutated("spacing = 1.2", "spacing = 1.1"),
            &[],
            "region[0].spacing",
        ),
        (
            "probe-outside",
            mutated("at = [24.0, 0.0]", "at = [24.0, 7.0]"),
            &[],
            "probe[1].at",
        ),
        ("dt", mutated("dt = 5.0e-4", "dt = 0.0"), &[], "time.dt"),
        ("t-end", mutated("t_end = 0.5", "t_end = -1.0"), &[], "time.t_end"),
        (
            "bem-damping-without-bem",
            mutated("t_end = 0.5", "t_end = 0.5\nbem_rayleigh_beta = 1.0e-4"),
            &[],
            "time.bem_rayleigh_beta",
        ),
        (
            "integrator",
            mutated("integrator = \"newmark-modified\"", "integrator = \"euler\""),
            &[],
            "time.integrator",
        ),
        (
            "explicit-dt",
            mutated("integrator = \"newmark-modified\"", "integrator = \"cdm\""),
            &[],
            "time.dt",
        ),
        (
            "bc-off-boundary",
            mutated(
                "segment = [[0.0, -6.0], [0.0, 6.0]]",
                "segment = [[1.0, -6.0], [1.0, 6.0]]",
            ),
            &[],
            "bc[0].segment",
        ),
        (
            "load-both",
            mutated(
                "total_force = [0.0, -1000.0]",
                "total_force = [0.0, -1000.0]\ntraction = [0.0, 1.0]",
            ),
            &[],
            "load[0]",
        ),
        (
            "step-order",
            mutated("t0 = 0.0, t1 = 0.5", "t0 = 0.5, t1 = 0.1"),
            &[],
            "load[0].time.t1",
        ),
        (
            "overlap",
            mutated(
                "[[bc]]",
                "[[region]]\nkind = \"pd\"\nmin = [40.0, 0.0]\nmax = [60.0, 12.0]\nspacing = 1.0\n\n[[bc]]",
            ),
            &[],
            "region[1]",
        ),
        (
            "pd-key-in-bem",
            mutated("kind = \"pd\"", "kind = \"bem\""),
            &[],
            "region[0]: unknown field `horizon_factor`",
        ),
        #[cfg(not(feature = "suitesparse"))]
        (
            "backend",
            mutated("[time]", "[solver]\nbackend = \"umfpack\"\n\n[time]"),
            &[],
            "solver.backend",
        ),
        (
            "umfpack-refinement",
            mutated("[time]", "[solver]\numfpack_refinement_steps = 11\n\n[time]"),
            &[],
            "solver.umfpack_refinement_steps",
        ),
        ("toml-syntax", mutated("[material]", "[material"), &[], "toml"),
        ("cli-dt", mutated("dt = 5.0e-4", "dt = 5.0e-4"), &["--dt=-1"], "--dt"),
    ];
    for (name, text, extra, key) in cases {
        assert_refused(name, text, extra, key);
    }
}

const BEM_SHORT: &str = "cases/cantilever/bem_only_transient_short.toml";

fn bem_mutated(from: &str, to: &str) -> String {
    mutated_case(BEM_SHORT, from, to)
}

const COUPLED_SHORT: &str = "cases/cantilever/two_sub_transient_short.toml";

fn coupled_mutated(from: &str, to: &str) -> String {
    mutated_case(COUPLED_SHORT, from, to)
}

#[test]
fn bem_bad_input_is_refused_with_the_key() {
    let cases: &[(&str, String, &str)] = &[
        (
            "bem-spacing",
            bem_mutated("spacing = 3.0", "spacing = 2.5"),
            "region[0].spacing",
        ),
        (
            "bem-support",
            bem_mutated("internal = [7, 1]", "internal = [7, 1]\nrbf_support = -1.0"),
            "region[0].rbf_support",
        ),
        (
            "two-clamps-at-a-corner",
            bem_mutated("[[load]]", "[[bc]]\nsegment = [[0.0, -6.0], [48.0, -6.0]]\n\n[[load]]"),
            "bc[1]: the corner (0, -6)",
        ),
        (
            "bem-touches-bem",
            bem_mutated(
                "[[bc]]",
                "[[region]]\nkind = \"bem\"\nmin = [48.0, -6.0]\nmax = [60.0, 6.0]\nspacing = 3.0\n\n[[bc]]",
            ),
            "region[1]: touches region[0]: BEM-BEM",
        ),
        // BEM-PD interfaces (SPEC §1.3), on the two-subdomain cantilever
        (
            "interface-without-pd-edge-nodes",
            // a PD region of 8.5 cells with its left row cell-centred
            coupled_mutated(
                "nodes_on_edges = [\"left\", \"right\", \"bottom\", \"top\"]",
                "nodes_on_edges = [\"right\", \"bottom\", \"top\"]",
            )
            .replace("max = [48.0, 6.0]", "max = [49.5, 6.0]")
            .replace("[[48.0, -6.0], [48.0, 6.0]]", "[[49.5, -6.0], [49.5, 6.0]]"),
            "region[1].nodes_on_edges: must list \"left\"",
        ),
        (
            "interface-spacing",
            coupled_mutated(
                "edge_spacing = [2.0, 3.0, 2.0, 3.0]",
                "edge_spacing = [2.0, 1.5, 2.0, 3.0]",
            ),
            "region[0].edge_spacing: the right edge (an interface",
        ),
        (
            "parallel-edge-spacing",
            coupled_mutated(
                "edge_spacing = [2.0, 3.0, 2.0, 3.0]",
                "edge_spacing = [2.0, 3.0, 2.0, 1.5]",
            ),
            "region[0].edge_spacing: the left edge (parallel",
        ),
        (
            "interface-covers-part-of-the-bem-edge",
            coupled_mutated("min = [24.0, -6.0]", "min = [24.0, -3.0]")
                .replace("[[48.0, -6.0], [48.0, 6.0]]", "[[48.0, -3.0], [48.0, 6.0]]"),
            "region[0]: its right edge meets PD region[1] over only part",
        ),
        (
            // a taller PD region whose rows sit half a spacing off the BEM nodes
            "interface-nodes-off-the-lattice",
            coupled_mutated("min = [24.0, -6.0]", "min = [24.0, -7.5]")
                .replace("max = [48.0, 6.0]", "max = [48.0, 7.5]"),
            "region[0]: its interface node (24, -6) is not a node of PD region[1]",
        ),
        (
            "clamp-meets-an-interface-at-a-corner",
            coupled_mutated(
                "segment = [[0.0, -6.0], [0.0, 6.0]]",
                "segment = [[0.0, -6.0], [24.0, -6.0]]",
            ),
            "region[0]: the corner (24, -6) joins an interface edge and another interface or prescribed edge",
        ),
        (
            "precrack-into-a-bem-region",
            coupled_mutated(
                "[time]",
                "[fracture]\nprecracks = [[[30.0, 0.0], [20.0, 0.0]]]\n\n[time]",
            )
            .replace("density = 1.0", "density = 1.0\nfracture_energy = 100.0"),
            "fracture.precracks[0]: [[30.0, 0.0], [20.0, 0.0]] enters BEM region[0]",
        ),
        (
            "load-on-the-interface",
            coupled_mutated(
                "segment = [[48.0, -6.0], [48.0, 6.0]]",
                "segment = [[24.0, -6.0], [24.0, 6.0]]",
            ),
            "load[0].segment: [[24.0, -6.0], [24.0, 6.0]] runs along the interface",
        ),
    ];
    for (name, text, key) in cases {
        assert_refused(name, text, &[], key);
    }
}

#[test]
fn bem_static_and_run() {
    let out = scratch("bem");
    bempd_ok(&["static", BEM_SHORT, "--out", out.to_str().unwrap(), "--quiet"]);
    let s = read_json(&out.join("static.json"));
    let uy = s["probes"][0]["uy"].as_f64().unwrap();
    // Timoshenko's −8.90e-3 m (SPEC §5); the coarse 3 m spacing stays within
    // a few per cent (the 1.5 m case is checked to 1 % in bem::matrices).
    assert!((uy / -8.9e-3 - 1.0).abs() < 0.05, "{uy}");
    bempd_ok(&[
        "run",
        BEM_SHORT,
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--t-end",
        "0.05",
    ]);
    let s = read_json(&out.join("summary.json"));
    // 48/3 nodes on each long edge and 12/3 on each short one.
    assert_eq!(s["nodes"]["bem_boundary"], 40);
    assert_eq!(s["nodes"]["bem_internal"], 7);
    // the default backend, auto, is faer; this BEM-only K* (47 nodes) is
    // small enough for faer's general solver to factor it dense
    assert_eq!(s["solver"]["backend"], "faer-dense");
    // K* once, and the non-diagonal M̄ once for the initial acceleration
    // (the step load acts at t = 0).
    assert_eq!(s["solver"]["factorizations"], 2);
    assert!(s["timing_s"]["bem_matrices"].as_f64().unwrap() > 0.0);
    // Modes of the unsymmetric condensed system: real, and ω1 near the
    // Timoshenko beam's 27.63 rad/s (coarse 3 m spacing: within 5 %).
    bempd_ok(&[
        "modes",
        BEM_SHORT,
        "--count",
        "3",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    let m = read_json(&out.join("modes.json"));
    let w1 = m["omega"][0].as_f64().unwrap();
    assert!((w1 / 27.627 - 1.0).abs() < 0.05, "{w1}");
    assert!(m["omega_imag"]
        .as_array()
        .unwrap()
        .iter()
        .all(|v| v.as_f64().unwrap() == 0.0));
    std::fs::remove_dir_all(&out).unwrap();
}

#[cfg(not(feature = "suitesparse"))]
#[test]
fn unbuilt_backend_on_the_command_line() {
    let out = scratch("backend-cli");
    let o = bempd(&[
        "run",
        SHORT,
        "--backend",
        "cholmod",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    // Built without the `suitesparse` feature: a one-line input error.
    let err = assert_input_error(&o, "solver.backend", "unbuilt backend");
    assert!(err.contains("--features suitesparse"), "{err}");
    assert!(!out.exists());
}

const NOTCHED_SHORT: &str = "cases/notched_plate/pd_12mpa_short.toml";

/// `--backend auto` (also the default) takes the backend measured fastest
/// for the matrix kind: faer, with or without SuiteSparse built in (its LLᵀ
/// for SPD K*; for the unsymmetric K* and M̄ of a coupled model its general
/// solver, here its dense LU: this cantilever has 152 DOFs, at most
/// `linsolve::dense::MAX_N`). The summary and the console line name the
/// solver used.
#[test]
fn backend_auto_picks_the_fastest_for_the_matrix_kind() {
    let dir = scratch("backend-auto");
    std::fs::create_dir_all(&dir).unwrap();
    // unsymmetric (BEM present), SPD, and SPD with bonds that break
    let cases = [
        (COUPLED_SHORT, "2e-3", "faer-dense"),
        (SHORT, "5e-3", "faer-llt"),
        (NOTCHED_SHORT, "4e-7", "faer-llt"),
    ];
    for (case, t_end, want) in cases {
        for backend in [&["--backend", "auto"][..], &[]] {
            let out = dir.join("out");
            let mut args = vec!["run", case, "--t-end", t_end, "--out", out.to_str().unwrap()];
            args.extend_from_slice(backend);
            let o = bempd_ok(&args);
            let s = read_json(&out.join("summary.json"));
            assert_eq!(s["solver"]["backend"], want, "{case} {backend:?}");
            let stdout = String::from_utf8_lossy(&o.stdout);
            assert!(stdout.contains(&format!("({want}, factorizations")), "{stdout}");
            std::fs::remove_dir_all(&out).unwrap();
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Runs `case` with `backend`; returns its history and summary.
#[cfg(feature = "suitesparse")]
fn run_with_backend(case: &str, backend: &str) -> (bempd::output::history::History, serde_json::Value) {
    let name = format!(
        "backend-{backend}-{}",
        Path::new(case).file_stem().unwrap().to_string_lossy()
    );
    let out = scratch(&name);
    bempd_ok(&[
        "run",
        case,
        "--backend",
        backend,
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    let h = bempd::output::history::History::read_csv(&out.join("history.csv")).unwrap();
    let s = read_json(&out.join("summary.json"));
    std::fs::remove_dir_all(&out).unwrap();
    (h, s)
}

/// Largest |difference| of two histories' probe columns relative to the
/// largest peak of them (as the regression suite measures it); the
/// broken-bond counts must agree exactly.
#[cfg(feature = "suitesparse")]
fn history_difference(a: &bempd::output::history::History, b: &bempd::output::history::History) -> f64 {
    assert_eq!(a.columns, b.columns);
    assert_eq!(a.t, b.t);
    let probes: Vec<usize> = (0..b.columns.len())
        .filter(|&c| b.columns[c] != "broken_bonds")
        .collect();
    if let Some(c) = b.columns.iter().position(|c| c == "broken_bonds") {
        assert_eq!(a.column(c), b.column(c), "broken bonds differ");
    }
    let peak = probes
        .iter()
        .flat_map(|&c| b.column(c))
        .fold(0.0, |m: f64, v| m.max(v.abs()));
    let diff = probes
        .iter()
        .flat_map(|&c| a.column(c).into_iter().zip(b.column(c)))
        .fold(0.0, |m: f64, (x, y)| m.max((x - y).abs()));
    diff / peak
}

/// UMFPACK and CHOLMOD give faer's histories: the PD cantilever (SPD K*),
/// the two-subdomain cantilever (unsymmetric: UMFPACK only) and the
/// notched plate, whose broken bonds go through CHOLMOD's downdates.
#[cfg(feature = "suitesparse")]
#[test]
fn suitesparse_backends_give_the_faer_histories() {
    // The backends order and pivot differently, so the histories differ by
    // round-off grown over the run: measured 3e-12 (coupled, UMFPACK) to
    // 9e-12 (notched plate, CHOLMOD) of the peak here, with the same broken
    // bonds at every step; 1e-9 as in tests/reference/manifest.toml.
    let cases: [(&str, &[&str]); 3] = [
        (SHORT, &["umfpack", "cholmod"]),
        (COUPLED_SHORT, &["umfpack"]),
        (NOTCHED_SHORT, &["umfpack", "cholmod"]),
    ];
    for (case, backends) in cases {
        let (want, _) = run_with_backend(case, "faer");
        for &backend in backends {
            let (got, s) = run_with_backend(case, backend);
            let d = history_difference(&got, &want);
            assert!(d <= 1e-9, "{case} with {backend}: {d:e}");
            let solver = &s["solver"];
            assert!(solver["backend"].as_str().unwrap().starts_with(backend), "{solver}");
            if case == NOTCHED_SHORT && backend == "cholmod" {
                // every broken bond downdates the factor; none refactors
                assert!(s["bonds"]["broken"].as_u64().unwrap() > 0);
                assert_eq!(solver["low_rank_updates"], s["bonds"]["broken"]);
                assert_eq!(solver["break_refactors"], 0);
                assert_eq!(solver["factorizations"], 1);
            }
        }
    }
}

#[cfg(feature = "suitesparse")]
#[test]
fn backend_cholmod_refuses_an_unsymmetric_model() {
    let out = scratch("backend-cholmod-coupled");
    let o = bempd(&[
        "run",
        COUPLED_SHORT,
        "--backend",
        "cholmod",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_input_error(&o, "solver.backend", "cholmod on a coupled case");
    assert!(!out.exists());
}

#[test]
fn a_diverging_run_stops_and_keeps_its_history() {
    // cdm at 5e-4 s, above its stable step (~2.9e-4 s on this lattice),
    // forced: the run must stop with the step and time, exit code 3, and
    // keep the history recorded up to there.
    let out = scratch("diverge");
    let o = bempd(&[
        "run",
        SHORT,
        "--integrator",
        "cdm",
        "--force",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(o.status.code(), Some(3), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("diverged at step"), "{err}");
    let s = read_json(&out.join("summary.json"));
    assert_eq!(s["status"], "diverged");
    let steps = s["steps"].as_u64().unwrap() as usize;
    assert!(steps > 0 && steps < 1000, "{steps}");
    let hist = std::fs::read_to_string(out.join("history.csv")).unwrap();
    assert_eq!(hist.lines().count(), 1 + steps + 1);
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn regress_passes_on_the_stored_histories() {
    let out = scratch("regress");
    let o = bempd(&["regress", "--quiet", "--out", out.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{text}{}", String::from_utf8_lossy(&o.stderr));
    // every [[case]] of tests/reference/manifest.toml
    let manifest =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/reference/manifest.toml")).unwrap();
    let n_cases = manifest.lines().filter(|l| l.trim() == "[[case]]").count();
    assert_eq!(text.lines().filter(|l| l.starts_with("ok ")).count(), n_cases, "{text}");
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn a_probe_between_bem_nodes_uses_the_region_interpolation() {
    // Static BEM cantilever with an extra probe at (30, 1.7), not a node:
    // the RBF + linear interpolation of the nodal displacements against
    // Timoshenko & Goodier's field there (end-corner clamp, SPEC §5).
    let dir = scratch("bem-probe");
    std::fs::create_dir_all(&dir).unwrap();
    let case = dir.join("case.toml");
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/cantilever/bem_only_transient.toml"))
            .unwrap()
            .replacen("[[probe]]", "[[probe]]\nname = \"C\"\nat = [30.0, 1.7]\n\n[[probe]]", 1);
    std::fs::write(&case, text).unwrap();
    bempd_ok(&[
        "static",
        case.to_str().unwrap(),
        "--out",
        dir.join("out").to_str().unwrap(),
        "--quiet",
    ]);
    let s = read_json(&dir.join("out/static.json"));
    let c = &s["probes"][0];
    assert_eq!(c["name"], "C");
    let beam = bempd::reference::Cantilever {
        length: 48.0,
        depth: 12.0,
        young: 3e7,
        poisson: 0.3,
        load: 1000.0,
        plane: bempd::reference::Plane::Stress,
    };
    let exact = beam.displacement_with(30.0, 1.7, bempd::reference::FixedEnd::EndCorners);
    let (ux, uy) = (c["ux"].as_f64().unwrap(), c["uy"].as_f64().unwrap());
    // The nodal field is within 0.16 % of the tip deflection of Timoshenko's
    // (bem::matrices); the interpolation between nodes 3 m apart adds a
    // little: 1 % of the local deflection bounds both.
    assert!((uy - exact[1]).abs() < 1e-2 * exact[1].abs(), "uy {uy} vs {}", exact[1]);
    assert!((ux - exact[0]).abs() < 1e-2 * exact[1].abs(), "ux {ux} vs {}", exact[0]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn static_reports_the_clamp_reaction() {
    // The clamp carries the 1000 N end load. PD: exactly, by the translation
    // invariance of the bond forces (round-off of ~1e4 bond terms: 1e-9).
    // BEM: collocation does not enforce global equilibrium and the clamped
    // corners are stress singularities: 0.2 % short at 3 m spacing
    // (measured 0.21 % at 1.5 m); 1 % bounds it.
    for (case, tol) in [(SHORT, 1e-9), (BEM_SHORT, 1e-2)] {
        let out = scratch("reaction");
        bempd_ok(&["static", case, "--out", out.to_str().unwrap(), "--quiet"]);
        let s = read_json(&out.join("static.json"));
        let f = &s["reactions"][0]["force"];
        let (fx, fy) = (f[0].as_f64().unwrap(), f[1].as_f64().unwrap());
        assert!(
            (fy - 1000.0).abs() < tol * 1000.0 && fx.abs() < tol * 1000.0,
            "{case}: {fx}, {fy}"
        );
        std::fs::remove_dir_all(&out).unwrap();
    }
}

#[test]
fn coupled_static_against_timoshenko_and_pd_only() {
    let out = scratch("coupled-static");
    // Collocation case Δx = 1: BEM on 0-24 m, PD on 24-48 m.
    bempd_ok(&[
        "static",
        "cases/cantilever/collocation_dx1.toml",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    let s = read_json(&out.join("static.json"));
    let (a, b) = (
        s["probes"][0]["uy"].as_f64().unwrap(),
        s["probes"][1]["uy"].as_f64().unwrap(),
    );
    // The PD-only plate of the same Δx = 1 (δ = 3 m on a 12 m plate).
    let pd_case = scratch("coupled-static-pd").join("pd_dx1.toml");
    std::fs::create_dir_all(pd_case.parent().unwrap()).unwrap();
    let pd_text = mutated_case(
        "cases/cantilever/pd_only_transient.toml",
        "spacing = 0.4",
        "spacing = 1.0",
    );
    std::fs::write(&pd_case, pd_text).unwrap();
    let pd_out = pd_case.parent().unwrap().join("out");
    bempd_ok(&[
        "static",
        pd_case.to_str().unwrap(),
        "--out",
        pd_out.to_str().unwrap(),
        "--quiet",
    ]);
    let pd_a = read_json(&pd_out.join("static.json"))["probes"][0]["uy"]
        .as_f64()
        .unwrap();
    // Timoshenko (SPEC §5, reference::timoshenko): uy(48, 0) = −8.900e-3 m,
    // uy(24, 0) = −2.850e-3 m. B lies on the interface with the BEM half
    // between it and the clamp: within 1 % (measured −0.07 %; the BEM-only
    // plate is −0.08 % at A). A adds the PD half, softer than the continuum
    // within δ of its free edges: it must lie between Timoshenko and the
    // PD-only plate of the same Δx (measured −9.42e-3 m, PD-only −9.80e-3 m).
    assert!((b / -2.850e-3 - 1.0).abs() < 0.01, "B: {b}");
    assert!(a < -8.9e-3 && a > pd_a, "A: {a}, PD-only {pd_a}");
    // The clamp carries the load: the consistent interface weights transmit
    // the force in full, the BEM's own equilibrium error remains (measured
    // 994.8 N, −0.5 %).
    let ry = s["reactions"][0]["force"][1].as_f64().unwrap();
    assert!((ry / 1000.0 - 1.0).abs() < 0.01, "reaction {ry}");
    std::fs::remove_dir_all(&out).unwrap();
    std::fs::remove_dir_all(pd_case.parent().unwrap()).unwrap();
}

#[test]
fn coupled_spectrum_and_compare_report_growing_modes() {
    let out = scratch("coupled-modes");
    bempd_ok(&[
        "modes",
        COUPLED_SHORT,
        "--count",
        "2",
        "--spectrum",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    let m = read_json(&out.join("modes.json"));
    let sp = read_json(&out.join("spectrum.json"));
    let lam = sp["eigenvalues"].as_array().unwrap();
    assert_eq!(lam.len(), sp["n"].as_u64().unwrap() as usize);
    // Two independent methods, dense Schur of M⁻¹K and subspace iteration on
    // K⁻¹M, agree on ω1 to their convergence (1e-12 subspace, round-off).
    let w1_dense = lam[0][0].as_f64().unwrap().hypot(lam[0][1].as_f64().unwrap()).sqrt();
    let w1 = m["omega"][0].as_f64().unwrap();
    assert!((w1_dense / w1 - 1.0).abs() < 1e-8, "{w1_dense} vs {w1}");
    // The finding validation/cantilever_coupled.md explains: complex pairs,
    // i.e. modes that grow (measured 28 of 152, fastest e-fold 2.9 ms).
    assert!(sp["n_complex"].as_u64().unwrap() > 0);
    assert!(sp["max_growth_rate"].as_f64().unwrap() > 0.0);
    // The case damps them with β = 1e-4 s, above the smallest β that makes
    // every mode decay (measured 6.9e-5 s): cdm then completes. Without the
    // damping it cannot damp them at any step and compare reports it as
    // diverged, while newmark-modified's numerical damping is not enough at
    // the paper's Δt either.
    let beta_min = sp["min_stiffness_damping"].as_f64().unwrap();
    assert!(beta_min > 0.0 && beta_min < 1e-4, "{beta_min}");
    let undamped = out.join("undamped.toml");
    std::fs::write(
        &undamped,
        coupled_mutated("rayleigh_beta = 1.0e-4", "rayleigh_beta = 0.0"),
    )
    .unwrap();
    for (case, want) in [
        (COUPLED_SHORT, ["cdm,completed", "newmark-modified,completed"]),
        (
            undamped.to_str().unwrap(),
            ["cdm,diverged at step", "newmark-modified,diverged at step"],
        ),
    ] {
        let cmp = out.join("cmp");
        bempd_ok(&[
            "compare",
            case,
            "--integrators",
            "cdm,newmark-modified",
            "--out",
            cmp.to_str().unwrap(),
            "--quiet",
        ]);
        let csv = std::fs::read_to_string(cmp.join("compare.csv")).unwrap();
        let rows: Vec<&str> = csv.lines().collect();
        assert!(rows[1].starts_with(want[0]), "{case}: {}", rows[1]);
        assert!(rows[2].starts_with(want[1]), "{case}: {}", rows[2]);
    }
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn pd_spectrum_is_real_and_matches_the_modes() {
    // A PD-only K and M are symmetric, M diagonal and positive, K positive
    // definite once clamped: every eigenvalue of M⁻¹K is real and positive,
    // and the smallest is ω1² from the subspace iteration.
    let out = scratch("pd-spectrum");
    bempd_ok(&[
        "modes",
        SHORT,
        "--count",
        "1",
        "--spectrum",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    let sp = read_json(&out.join("spectrum.json"));
    assert_eq!(sp["n_complex"], 0);
    assert_eq!(sp["n_negative_real"], 0);
    let l0 = &sp["eigenvalues"][0];
    let w1_dense = l0[0].as_f64().unwrap().sqrt();
    let w1 = read_json(&out.join("modes.json"))["omega"][0].as_f64().unwrap();
    // both converged to round-off / 1e-12 (subspace iteration)
    assert!((w1_dense / w1 - 1.0).abs() < 1e-8, "{w1_dense} vs {w1}");
    std::fs::remove_dir_all(&out).unwrap();
}

/// Reads a Matrix Market file written by `--dump-matrices` as CSC.
fn read_mtx(p: &Path) -> sprs::CsMat<f64> {
    sprs::io::read_matrix_market::<f64, usize, _>(p)
        .unwrap_or_else(|e| panic!("{}: {e:?}", p.display()))
        .to_csc()
}

fn assert_same_matrix(name: &str, a: &sprs::CsMat<f64>, b: &sprs::CsMat<f64>) {
    assert_eq!(a.shape(), b.shape(), "{name}");
    assert_eq!(a.indptr().raw_storage(), b.indptr().raw_storage(), "{name}: pattern");
    assert_eq!(a.indices(), b.indices(), "{name}: pattern");
    // shortest round-trip formatting: the values come back bit for bit
    assert_eq!(a.data(), b.data(), "{name}: values");
}

#[test]
fn dump_matrices_writes_what_the_library_assembles() {
    use bempd::run::Prepared;
    use bempd::simulation::Simulation;
    // PD-only (SPD) and the coupled BEM | PD cantilever (unsymmetric, Rayleigh damping in K*)
    for (case, integrator) in [
        (SHORT, "newmark-modified"),
        ("cases/cantilever/two_sub_transient_short.toml", "generalized-alpha"),
    ] {
        let dir = scratch(&format!("dump-{integrator}"));
        let mtx = dir.join("matrices");
        bempd_ok(&[
            "run",
            case,
            "--integrator",
            integrator,
            "--t-end",
            "0.002",
            "--out",
            dir.join("out").to_str().unwrap(),
            "--dump-matrices",
            mtx.to_str().unwrap(),
            "--quiet",
        ]);
        let prep = Prepared::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join(case)).unwrap();
        let settings = prep.settings(bempd::integrate::Method::from_name(integrator), None, Some(0.002), None);
        let sim = Simulation::new(&prep.model, &prep.system, settings).unwrap();
        let c = sim.kstar_coefficients().expect("implicit scheme");
        // these cases have no BEM-confined damping: K* = c_M M + c_K K
        assert_eq!(c.kb, 0.0);
        let (cm, ck) = (c.m, c.k);
        let (m, k, kstar) = (
            read_mtx(&mtx.join("M.mtx")),
            read_mtx(&mtx.join("K.mtx")),
            read_mtx(&mtx.join("Kstar.mtx")),
        );
        assert_same_matrix("M", &m, &prep.system.M);
        assert_same_matrix("K", &k, &prep.system.K);
        assert_same_matrix("K*", &kstar, &prep.system.combination(c));
        // K* = c_M M + c_K K entrywise on the shared pattern
        assert_eq!(kstar.indices(), k.indices());
        for ((s, mv), kv) in kstar.data().iter().zip(m.data()).zip(k.data()) {
            assert_eq!(*s, cm * mv + ck * kv);
        }
        let n = prep.system.n();
        assert_eq!(kstar.shape(), (n, n));
        // nothing else in the folder (no temporaries left)
        assert_eq!(std::fs::read_dir(&mtx).unwrap().count(), 3);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[test]
fn dump_matrices_of_an_explicit_run_has_no_kstar() {
    let dir = scratch("dump-cdm");
    let mtx = dir.join("m");
    let o = bempd_ok(&[
        "run",
        SHORT,
        "--integrator",
        "cdm",
        "--dt",
        "1e-4",
        "--t-end",
        "0.001",
        "--out",
        dir.join("out").to_str().unwrap(),
        "--dump-matrices",
        mtx.to_str().unwrap(),
    ]);
    assert!(mtx.join("M.mtx").exists() && mtx.join("K.mtx").exists());
    assert!(!mtx.join("Kstar.mtx").exists());
    assert!(String::from_utf8_lossy(&o.stdout).contains("no Kstar.mtx: cdm is explicit"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn dump_matrices_into_a_bad_folder_is_refused() {
    let dir = scratch("dump-bad");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("a_file");
    std::fs::write(&file, "not a folder").unwrap();
    let out = dir.join("out");
    for bad in [file.clone(), file.join("below")] {
        let o = bempd(&[
            "run",
            SHORT,
            "--out",
            out.to_str().unwrap(),
            "--dump-matrices",
            bad.to_str().unwrap(),
            "--quiet",
        ]);
        assert_input_error(&o, "--dump-matrices: ", "dump into a bad folder");
        assert!(!out.exists(), "output folder was created");
    }
    // a case that is refused writes no matrices either
    let mtx = dir.join("m");
    let o = bempd(&[
        "run",
        SHORT,
        "--integrator",
        "cdm",
        "--dt",
        "1e-2",
        "--out",
        out.to_str().unwrap(),
        "--dump-matrices",
        mtx.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!mtx.exists() && !out.exists());
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "not a folder");
    std::fs::remove_dir_all(&dir).unwrap();
}
