//! Command line (SPEC §3.1): clap types, turned into validated settings
//! before anything runs. `main.rs` only maps the outcome to an exit code.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use clap::{Args, Parser, Subcommand};

use crate::analysis::{natural_frequencies, static_solve};
use crate::case::Backend;
use crate::compare::{compare, CompareOptions};
use crate::error::{Error, InputError};
use crate::integrate::Method;
use crate::regress::{regress, RegressOptions};
use crate::run::{run_once, write_field_vtu, write_json, Prepared, RunOptions};
use crate::simulation::{mass_solver, stable_step};

/// bempd: dynamic crack propagation in 2D elastic bodies (BEM + bond-based PD).
#[derive(Debug, Parser)]
#[command(name = "bempd", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a transient analysis.
    Run(RunArgs),
    /// Run a case with several integrators and compare their histories.
    Compare(CompareArgs),
    /// Validate a case and print its discretization without running it.
    Check(CheckArgs),
    /// Solve K u = F with every load at its amplitude.
    Static(StaticArgs),
    /// Lowest natural frequencies of the discrete model.
    Modes(ModesArgs),
    /// Rerun the regression cases and compare with the stored histories.
    Regress(RegressArgs),
}

/// `bempd run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Case file (TOML).
    pub case: PathBuf,
    /// Integrator, overriding `time.integrator`.
    #[arg(long, value_enum)]
    pub integrator: Option<Method>,
    /// Time step in s, overriding `time.dt`.
    #[arg(long)]
    pub dt: Option<f64>,
    /// End time in s, overriding `time.t_end`.
    #[arg(long = "t-end")]
    pub t_end: Option<f64>,
    /// Linear solver backend, overriding `solver.backend`.
    #[arg(long, value_enum)]
    pub backend: Option<Backend>,
    /// Run an explicit scheme above its stable step estimate.
    #[arg(long)]
    pub force: bool,
    /// Also write M, K and K* (implicit integrators) of the solved system
    /// as Matrix Market files `M.mtx`, `K.mtx`, `Kstar.mtx` into DIR.
    #[arg(long = "dump-matrices", value_name = "DIR")]
    pub dump_matrices: Option<PathBuf>,
    #[command(flatten)]
    pub common: Common,
}

/// Options every subcommand has.
#[derive(Debug, Args)]
pub struct Common {
    /// Output folder (default `results/<case name>/`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// `bempd compare`.
#[derive(Debug, Args)]
pub struct CompareArgs {
    /// Case file (TOML).
    pub case: PathBuf,
    /// Comma-separated integrators (default: all seven).
    #[arg(long, value_delimiter = ',', value_enum)]
    pub integrators: Option<Vec<Method>>,
    /// Time step in s, overriding `time.dt`.
    #[arg(long)]
    pub dt: Option<f64>,
    /// End time in s, overriding `time.t_end`.
    #[arg(long = "t-end")]
    pub t_end: Option<f64>,
    /// Linear solver backend.
    #[arg(long, value_enum)]
    pub backend: Option<Backend>,
    #[command(flatten)]
    pub common: Common,
}

/// `bempd check`.
#[derive(Debug, Args)]
pub struct CheckArgs {
    /// Case file (TOML).
    pub case: PathBuf,
    /// Accepted for uniformity; check writes nothing.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `bempd static`.
#[derive(Debug, Args)]
pub struct StaticArgs {
    /// Case file (TOML).
    pub case: PathBuf,
    /// Linear solver backend.
    #[arg(long, value_enum)]
    pub backend: Option<Backend>,
    #[command(flatten)]
    pub common: Common,
}

/// `bempd modes`.
#[derive(Debug, Args)]
pub struct ModesArgs {
    /// Case file (TOML).
    pub case: PathBuf,
    /// How many frequencies.
    #[arg(long, default_value_t = 6)]
    pub count: usize,
    /// Also compute the whole spectrum of M⁻¹K (dense, up to 3000 DOFs):
    /// complex and negative eigenvalues, growth rates (spectrum.json).
    #[arg(long)]
    pub spectrum: bool,
    /// Linear solver backend.
    #[arg(long, value_enum)]
    pub backend: Option<Backend>,
    #[command(flatten)]
    pub common: Common,
}

/// `bempd regress`.
#[derive(Debug, Args)]
pub struct RegressArgs {
    /// Rewrite the stored histories with the new results (and say so).
    #[arg(long)]
    pub bless: bool,
    /// The manifest listing the regression cases.
    #[arg(long, default_value = "tests/reference/manifest.toml")]
    pub manifest: PathBuf,
    /// Where the reruns write (default `results/regress/`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// What a finished command reports besides its files.
pub enum Outcome {
    /// Success.
    Done,
    /// A run that stopped early: its outputs were written up to there.
    Stopped(Error),
}

fn default_out(out: &Option<PathBuf>, case: &str) -> PathBuf {
    out.clone().unwrap_or_else(|| Path::new("results").join(case))
}

fn check_dt(key: &str, v: Option<f64>) -> Result<(), InputError> {
    match v {
        Some(x) if !(x.is_finite() && x > 0.0) => Err(InputError::new(key, format!("must be > 0, got {x}"))),
        _ => Ok(()),
    }
}

/// Executes a parsed command line.
pub fn execute(cli: Cli, stop: &AtomicBool) -> Result<Outcome, Error> {
    match cli.command {
        Command::Run(a) => {
            check_dt("--dt", a.dt)?;
            check_dt("--t-end", a.t_end)?;
            if let Some(d) = &a.dump_matrices {
                crate::output::mtx::check_dump_dir(d)?;
            }
            let prep = Prepared::from_file(&a.case)?;
            let mut settings = prep.settings(a.integrator, a.dt, a.t_end, a.backend);
            settings.time.force |= a.force;
            if settings.time.dt > settings.time.t_end {
                return Err(InputError::new("--dt", format!("must be <= t_end = {}", settings.time.t_end)).into());
            }
            let out = default_out(&a.common.out, &prep.case.name);
            let explicit = settings.method.is_explicit();
            let report = run_once(
                prep,
                settings,
                &RunOptions {
                    out: out.clone(),
                    quiet: a.common.quiet,
                    stop: Some(stop),
                    dump_matrices: a.dump_matrices.clone(),
                },
            )?;
            let s = &report.summary;
            if !a.common.quiet {
                println!(
                    "{}: {} {} steps of {:e} s with {} in {:.3} s ({}, factorizations {}, stepping {:.3} s); results in {}",
                    s.case,
                    s.status,
                    s.steps,
                    s.dt,
                    s.integrator,
                    s.timing_s.total,
                    s.solver.backend,
                    s.solver.factorizations,
                    s.timing_s.stepping,
                    out.display()
                );
                if let Some(d) = &a.dump_matrices {
                    if explicit {
                        println!(
                            "matrices M.mtx, K.mtx in {} (no Kstar.mtx: {} is explicit and factors no K*)",
                            d.display(),
                            s.integrator
                        );
                    } else {
                        println!("matrices M.mtx, K.mtx, Kstar.mtx in {}", d.display());
                    }
                }
            }
            Ok(report.error.map_or(Outcome::Done, Outcome::Stopped))
        }
        Command::Compare(a) => {
            check_dt("--t-end", a.t_end)?;
            check_dt("--dt", a.dt)?;
            let prep = Prepared::from_file(&a.case)?;
            let out = default_out(&a.common.out, &prep.case.name);
            let methods = a.integrators.unwrap_or_else(|| Method::ALL.to_vec());
            let table = compare(
                &prep,
                &CompareOptions {
                    methods,
                    dt: a.dt,
                    t_end: a.t_end,
                    backend: a.backend,
                    out: out.clone(),
                    quiet: a.common.quiet,
                    stop: Some(stop),
                },
            )?;
            if !a.common.quiet {
                print!("{table}");
                println!("results in {}", out.display());
            }
            Ok(Outcome::Done)
        }
        Command::Check(a) => {
            let prep = Prepared::from_file(&a.case)?;
            print!("{}", check_report(&prep)?);
            Ok(Outcome::Done)
        }
        Command::Static(a) => {
            let prep = Prepared::from_file(&a.case)?;
            let sol = static_solve(&prep.model, &prep.system, prep.case.solver.choice(a.backend))?;
            let out = default_out(&a.common.out, &prep.case.name);
            std::fs::create_dir_all(&out).map_err(|e| Error::io(&out, e))?;
            let probes: Vec<serde_json::Value> = prep
                .model
                .probes
                .iter()
                .map(|p| {
                    let d = p.displacement(&sol.u_all);
                    serde_json::json!({"name": p.name, "at": p.at.to_array(), "ux": d[0], "uy": d[1]})
                })
                .collect();
            // Reaction force per [[bc]], N: the sum over its prescribed DOFs.
            let mut per_bc = vec![[0.0f64; 2]; prep.case.bcs.len()];
            for (p, r) in prep.model.dofs.prescribed.iter().zip(&sol.reactions) {
                per_bc[p.bc][p.dof % 2] += r;
            }
            let reactions: Vec<serde_json::Value> = per_bc
                .iter()
                .enumerate()
                .map(|(k, f)| serde_json::json!({"bc": k, "force": f}))
                .collect();
            write_json(
                &out.join("static.json"),
                &serde_json::json!({ "probes": probes, "reactions": reactions }),
            )?;
            let zero = vec![0.0; sol.u_all.len()];
            let no_damage = vec![0.0; prep.model.n_real];
            write_field_vtu(&out.join("static.vtu"), &prep.model, &sol.u_all, &zero, &no_damage)?;
            if !a.common.quiet {
                for p in &probes {
                    println!(
                        "{}: ux = {:.6e} m, uy = {:.6e} m",
                        p["name"].as_str().unwrap_or("?"),
                        p["ux"].as_f64().unwrap_or(f64::NAN),
                        p["uy"].as_f64().unwrap_or(f64::NAN)
                    );
                }
                for r in &reactions {
                    println!("reaction of bc[{}]: {:?} N", r["bc"], r["force"]);
                }
                println!("results in {}", out.display());
            }
            Ok(Outcome::Done)
        }
        Command::Modes(a) => {
            if a.count == 0 {
                return Err(InputError::new("--count", "must be >= 1, got 0").into());
            }
            let prep = Prepared::from_file(&a.case)?;
            let out = default_out(&a.common.out, &prep.case.name);
            // The spectrum first: it is what tells why the iteration for
            // the lowest modes may fail (e.g. a free body's zero modes).
            let spectrum = if a.spectrum {
                let sp = crate::analysis::spectrum(&prep.system)?;
                std::fs::create_dir_all(&out).map_err(|e| Error::io(&out, e))?;
                write_json(&out.join("spectrum.json"), &sp)?;
                Some(sp)
            } else {
                None
            };
            let modes = natural_frequencies(&prep.system, a.count, prep.case.solver.choice(a.backend))?;
            std::fs::create_dir_all(&out).map_err(|e| Error::io(&out, e))?;
            write_json(&out.join("modes.json"), &modes)?;
            if !a.common.quiet {
                if modes.omega_imag.iter().any(|w| w.abs() > 1e-9 * modes.omega[0].abs()) {
                    println!("warning: complex eigenvalues (see omega_imag in modes.json)");
                }
                for (k, w) in modes.omega.iter().enumerate() {
                    println!(
                        "omega[{}] = {:.6} rad/s  (f = {:.6} Hz, T = {:.6} s)",
                        k + 1,
                        w,
                        w / std::f64::consts::TAU,
                        std::f64::consts::TAU / w
                    );
                }
                if let Some(sp) = &spectrum {
                    println!(
                        "spectrum: {} eigenvalues, {} complex, {} with negative real part; max |omega^2| = {:.4e} (explicit limit 2/omega_max = {:.4e} s if all were real)",
                        sp.n,
                        sp.n_complex,
                        sp.n_negative_real,
                        sp.max_abs,
                        2.0 / sp.max_abs.sqrt()
                    );
                    if sp.max_growth_rate > 0.0 {
                        println!(
                            "spectrum: fastest growing mode: rate {:.4e} 1/s at |omega| = {:.4e} rad/s (grows e-fold in {:.4e} s)",
                            sp.max_growth_rate,
                            sp.fastest_growing_omega,
                            1.0 / sp.max_growth_rate
                        );
                        println!(
                            "spectrum: every mode decays with time.rayleigh_beta > {:.3e} s (damping ratio {:.2e} at omega[1])",
                            sp.min_stiffness_damping,
                            0.5 * sp.min_stiffness_damping * modes.omega[0]
                        );
                    }
                }
                println!("results in {}", out.display());
            }
            Ok(Outcome::Done)
        }
        Command::Regress(a) => {
            let ok = regress(&RegressOptions {
                manifest: a.manifest,
                bless: a.bless,
                out: a.out.unwrap_or_else(|| Path::new("results").join("regress")),
                quiet: a.quiet,
            })?;
            if ok {
                Ok(Outcome::Done)
            } else {
                Err(Error::Mismatch(
                    "regression: some histories differ from the stored ones (see above)".into(),
                ))
            }
        }
    }
}

/// The text `bempd check` prints.
pub fn check_report(prep: &Prepared) -> Result<String, Error> {
    use std::fmt::Write;
    let (case, model) = (&prep.case, &prep.model);
    let mut s = String::new();
    let _ = writeln!(s, "case {}: {}", case.name, case.description.trim());
    for (r, region) in model.regions.iter().enumerate() {
        match model.bem.iter().find(|b| b.region == r) {
            None => {
                let _ = writeln!(
                    s,
                    "  region {} (pd): {} nodes, spacing {} m, horizon {} m",
                    region.name,
                    region.nodes.len(),
                    region.spacing,
                    region.horizon
                );
            }
            Some(b) => {
                let _ = writeln!(
                    s,
                    "  region {} (bem): {} quadratic elements, {} boundary + {} internal nodes, smallest spacing {} m, RBF support {} m, reference length {} m",
                    region.name,
                    b.mesh.elements.len(),
                    b.mesh.nodes.len(),
                    b.mesh.internal.len(),
                    region.spacing,
                    b.support,
                    b.kelvin.ref_length
                );
            }
        }
    }
    let n = prep.node_counts();
    let _ = writeln!(
        s,
        "  nodes: {} total ({} pd, {} bem boundary, {} bem internal, {} interface), {} fictitious (clamp layers)",
        n.total, n.pd, n.bem_boundary, n.bem_internal, n.interface, n.fictitious
    );
    let _ = writeln!(
        s,
        "  dofs: {} free, {} prescribed; bonds: {}; mass {:.6e} kg",
        model.dofs.n_free(),
        model.dofs.prescribed.len(),
        model.bonds.len(),
        model.total_mass()
    );
    let mut mass = mass_solver(&prep.system, case.solver.choice(None), prep.system.kind(), false)?;
    let st = stable_step(&prep.system, &mut mass)?;
    let _ = writeln!(
        s,
        "  explicit stable step: {:.4e} s (power iteration, omega_max = {:.4e} rad/s){}",
        st.dt(),
        st.omega_max,
        st.dt_gershgorin
            .map(|g| format!(", Gershgorin bound {g:.4e} s"))
            .unwrap_or_default()
    );
    let _ = writeln!(
        s,
        "  time: {} with dt = {:e} s to {} s ({} steps)",
        case.time.integrator,
        case.time.dt,
        case.time.t_end,
        (case.time.t_end / case.time.dt - 1e-9).ceil()
    );
    if case.time.integrator.is_explicit() && case.time.dt > st.dt() {
        let _ = writeln!(
            s,
            "  warning: dt exceeds the explicit stable step; run will refuse without --force"
        );
    }
    for p in &model.probes {
        let in_bem = model
            .region_of
            .get(p.nodes[0])
            .is_some_and(|&r| model.bem.iter().any(|b| b.region as i32 == r));
        let how = if p.nodes.len() == 1 {
            "on a node".to_string()
        } else if in_bem {
            format!("BEM RBF interpolation over {} nodes", p.nodes.len())
        } else {
            format!("MLS over {} nodes", p.nodes.len())
        };
        let _ = writeln!(s, "  probe {} at ({}, {}): {how}", p.name, p.at.x, p.at.y);
    }
    Ok(s)
}
