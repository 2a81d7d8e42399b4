//! Running a case end to end: prepare (model, assembly) → simulate →
//! write outputs. Used by the CLI, the regression suite and the tests.
//!
//! Nothing is written before the case, the model and the integrator setup
//! have all been accepted: a bad case leaves no output folder.

use std::borrow::Cow;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::assembly::System;
use crate::case::{Backend, Case};
use crate::error::Error;
use crate::integrate::Method;
use crate::model::Model;
use crate::output::history::History;
use crate::output::plot::{plot_panels, LinePlot, Series};
use crate::output::summary::*;
use crate::output::vtu::{write_pvd, write_vtu, IntData, PointData};
use crate::simulation::{RunSettings, Simulation};

/// Wall time between checkpoints of `history.csv` during a run, s.
const CHECKPOINT_S: f64 = 5.0;

/// A case with its model and assembled system.
pub struct Prepared {
    /// The validated case.
    pub case: Case,
    /// The discrete model.
    pub model: Model,
    /// M, K, loads.
    pub system: System,
    /// Time to build the model, s.
    pub setup_s: f64,
    /// Time to assemble M and K (BEM matrices excluded: `system.bem_matrices_s`), s.
    pub assembly_s: f64,
}

impl Prepared {
    /// Builds the model and assembles M and K.
    pub fn new(case: Case) -> Result<Self, Error> {
        let t0 = Instant::now();
        let model = Model::build(&case)?;
        let setup_s = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let system = System::assemble(&model).map_err(Error::Solver)?;
        let assembly_s = t1.elapsed().as_secs_f64() - system.bem_matrices_s;
        Ok(Self {
            case,
            model,
            system,
            setup_s,
            assembly_s,
        })
    }

    /// Reads a case file and prepares it (reading counts as setup).
    pub fn from_file(path: &Path) -> Result<Self, Error> {
        let t0 = Instant::now();
        let case = Case::from_toml_file(path)?;
        let read_s = t0.elapsed().as_secs_f64();
        let mut p = Self::new(case)?;
        p.setup_s += read_s;
        Ok(p)
    }

    /// The case's own run settings with optional overrides.
    pub fn settings(
        &self,
        method: Option<Method>,
        dt: Option<f64>,
        t_end: Option<f64>,
        backend: Option<Backend>,
    ) -> RunSettings {
        let mut time = self.case.time.clone();
        if let Some(m) = method {
            time.integrator = m;
        }
        if let Some(dt) = dt {
            time.dt = dt;
        }
        if let Some(t) = t_end {
            time.t_end = t;
        }
        RunSettings {
            method: time.integrator,
            time,
            backend: backend.unwrap_or(self.case.solver.backend),
            umfpack_refinement_steps: self.case.solver.umfpack_refinement_steps,
            low_rank: self.case.solver.low_rank,
            max_rank: self.case.solver.max_rank,
            recheck: self.case.fracture.recheck,
            local_acceleration: true,
            fused_damping: true,
            tracked_products: true,
        }
    }

    /// Node counts for reports.
    pub fn node_counts(&self) -> NodeCounts {
        node_counts(&self.model)
    }
}

/// Node counts of `model` for reports.
fn node_counts(model: &Model) -> NodeCounts {
    let (pd, bem_boundary, bem_internal) = model.node_kinds();
    NodeCounts {
        pd,
        bem_boundary,
        bem_internal,
        interface: model
            .bem
            .iter()
            .flat_map(|b| &b.nodes[..b.mesh.nodes.len()])
            .filter(|&&g| model.bem.iter().all(|b| b.region as i32 != model.region_of[g]))
            .count(),
        total: model.n_real,
        fictitious: model.nodes.len() - model.n_real,
    }
}

/// How a run reports and where it writes.
pub struct RunOptions<'a> {
    /// Output folder (created when the run starts).
    pub out: PathBuf,
    /// No progress bar.
    pub quiet: bool,
    /// Raised by Ctrl-C.
    pub stop: Option<&'a AtomicBool>,
    /// Write M, K and K* in Matrix Market format into this folder
    /// (`--dump-matrices`) once the run is accepted.
    pub dump_matrices: Option<PathBuf>,
}

/// What a run produced.
pub struct RunReport {
    /// The summary written to `summary.json`.
    pub summary: Summary,
    /// The probe history written to `history.csv`.
    pub history: History,
    /// Why the run stopped early, if it did (the outputs are still written).
    pub error: Option<Error>,
}

/// Runs a prepared case and writes `summary.json`, `history.csv`,
/// `fields/*.vtu` + `fields.pvd` and `plots/history.png` into `opts.out`.
pub fn run(prep: &Prepared, settings: RunSettings, opts: &RunOptions) -> Result<RunReport, Error> {
    let parts = Parts {
        case: &prep.case,
        model: &prep.model,
        setup_s: prep.setup_s,
        assembly_s: prep.assembly_s,
    };
    run_parts(parts, Cow::Borrowed(&prep.system), settings, opts)
}

/// [`run`] of a case prepared for one run: the simulation takes the
/// system, and a run that breaks bonds changes it in place where `run`
/// copies it (57 MB on Kalthoff–Winkler at 2 mm).
pub fn run_once(prep: Prepared, settings: RunSettings, opts: &RunOptions) -> Result<RunReport, Error> {
    let Prepared {
        case,
        model,
        system,
        setup_s,
        assembly_s,
    } = prep;
    let parts = Parts {
        case: &case,
        model: &model,
        setup_s,
        assembly_s,
    };
    run_parts(parts, Cow::Owned(system), settings, opts)
}

/// What a run reads of its [`Prepared`] case besides the system.
struct Parts<'p> {
    case: &'p Case,
    model: &'p Model,
    setup_s: f64,
    assembly_s: f64,
}

fn run_parts(
    prep: Parts<'_>,
    system: Cow<'_, System>,
    settings: RunSettings,
    opts: &RunOptions,
) -> Result<RunReport, Error> {
    let t_total = Instant::now();
    let model = prep.model;
    let out_cfg = prep.case.output.clone();
    let method = settings.method;
    let (dofs, bem_matrices_s, bem_stages_s) = (system.n(), system.bem_matrices_s, system.bem_stages_s);
    let mut sim = Simulation::with_system(model, system, settings)?;
    // Everything is accepted: now the output folders may be created.
    if let Some(dir) = &opts.dump_matrices {
        crate::output::mtx::dump_system(dir, sim.system(), sim.kstar_coefficients())?;
    }
    let fields_dir = opts.out.join("fields");
    let plots_dir = opts.out.join("plots");
    for d in [&opts.out, &fields_dir] {
        std::fs::create_dir_all(d).map_err(|e| Error::io(d, e))?;
    }
    // an earlier run's field files and damage maps go (`remove_series`)
    for (dir, prefix, suffix) in [(&fields_dir, "field_", ".vtu"), (&plots_dir, "damage_", ".png")] {
        crate::output::remove_series(dir, prefix, suffix).map_err(|e| Error::io(dir, e))?;
    }
    let mut history = History::for_probes(model.probes.iter().map(|p| p.name.as_str()));
    // a fracture run also records the number of broken bonds
    let fracture = model.bonds.breakable();
    if fracture {
        history.columns.push(crate::regress::BROKEN_BONDS.into());
    }
    // every row the run records (the first, the recorded steps, the last),
    // room made once; past a million rows the history grows as it goes
    history.reserve((sim.n_steps / out_cfg.record_every.max(1) + 2).min(1 << 20));
    let mut tracker = crate::crack::CrackTracker::new(
        model,
        &prep.case.fracture.precracks,
        model.min_spacing,
        prep.case.fracture.angle_length,
    );
    let plots = prep.case.output.plots;
    if fracture && plots {
        std::fs::create_dir_all(&plots_dir).map_err(|e| Error::io(&plots_dir, e))?;
    }
    let points: Vec<[f64; 2]> = model.nodes[..model.n_real].iter().map(|p| p.to_array()).collect();
    let case_name = prep.case.name.clone();
    let mut u_all = vec![0.0; model.n_dofs()];
    let (mut u_field, mut v_field) = (vec![0.0; model.n_dofs()], vec![0.0; model.n_dofs()]);
    let mut row = vec![0.0; history.columns.len()];
    let mut pvd: Vec<(f64, String)> = Vec::new();
    let mut record = |sim: &Simulation<'_>, hist: &mut History| {
        model.expand_into(&sim.state().u, sim.state().t, &mut u_all);
        for (k, p) in model.probes.iter().enumerate() {
            let d = p.displacement(&u_all);
            row[2 * k] = d[0];
            row[2 * k + 1] = d[1];
        }
        if fracture {
            row[2 * model.probes.len()] = sim.broken_bonds() as f64;
            // the crack tip at every recorded step once bonds break
            if sim.broken_bonds() > 0 {
                tracker.sample(&model.nodes, sim.state().t, &sim.damage(), sim.broken_bonds());
            }
        }
        hist.push(sim.state().t, &row);
    };
    let mut write_field = |sim: &Simulation<'_>, pvd: &mut Vec<(f64, String)>| -> Result<(), Error> {
        let name = format!("field_{:06}.vtu", sim.step());
        field_vectors(model, sim, &mut u_field, &mut v_field);
        let damage = sim.damage();
        write_field_vtu(&fields_dir.join(&name), model, &u_field, &v_field, &damage)?;
        if fracture && plots {
            // a damage map next to each field file
            let png = plots_dir.join(format!("damage_{:06}.png", sim.step()));
            let title = format!("{}: damage at t = {:.4e} s", case_name, sim.state().t);
            crate::output::plot::plot_damage(&png, &title, &points, &damage, model.min_spacing, 1000)
                .map_err(|e| Error::io(&png, std::io::Error::other(e.to_string())))?;
        }
        pvd.push((sim.state().t, format!("fields/{name}")));
        Ok(())
    };
    record(&sim, &mut history);
    write_field(&sim, &mut pvd)?;
    let mut bar = progress_bar(sim.n_steps, opts.quiet);
    let t_step = Instant::now();
    let mut out_s = 0.0;
    let (rec_every, field_every) = (out_cfg.record_every, out_cfg.field_every);
    let history_path = opts.out.join("history.csv");
    let mut last_checkpoint = 0.0;
    let n_steps = sim.n_steps;
    let result = sim.run(opts.stop, |sim| {
        let last = sim.step() == n_steps;
        let (recorded, field, ticked) = (
            sim.step() % rec_every == 0 || last,
            (field_every > 0 && sim.step() % field_every == 0) || last,
            sim.step() % 16 == 0 || last,
        );
        if !(recorded || field || ticked) {
            // nothing to time (a clock read a step was 1-2 % of a small run)
            return Ok(());
        }
        let t0 = Instant::now();
        if recorded {
            record(sim, &mut history);
        }
        if field {
            write_field(sim, &mut pvd)?;
        }
        if ticked {
            let elapsed = t_step.elapsed().as_secs_f64();
            bar.tick(sim.step(), sim.state().t, elapsed);
            // Checkpoint: a killed run keeps its history up to the last few
            // seconds (atomic rewrite; Ctrl-C and divergence write it fully).
            if elapsed > last_checkpoint + CHECKPOINT_S {
                last_checkpoint = elapsed;
                history.write_csv(&history_path)?;
            }
        }
        out_s += t0.elapsed().as_secs_f64();
        Ok(())
    });
    bar.finish();
    let stepping = t_step.elapsed().as_secs_f64() - out_s;
    let error = match result {
        Ok(()) => None,
        Err(e @ (Error::Diverged { .. } | Error::Interrupted { .. })) => {
            // keep what was recorded, with the last state
            if history.t.last() != Some(&sim.state().t) {
                record(&sim, &mut history);
            }
            Some(e)
        }
        Err(e) => return Err(e),
    };
    write_pvd(&opts.out.join("fields.pvd"), &pvd).map_err(|e| Error::io(opts.out.join("fields.pvd"), e))?;
    history.write_csv(&history_path)?;
    let stats = sim.solver_stats();
    let energy = sim.energy();
    let status = match &error {
        None => "completed",
        Some(Error::Diverged { .. }) => "diverged",
        Some(_) => "interrupted",
    };
    let probes = model
        .probes
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let (ux, uy) = (history.column(2 * k), history.column(2 * k + 1));
            ProbeSummary {
                name: p.name.clone(),
                at: p.at.to_array(),
                peak_abs_u: ux.iter().zip(&uy).map(|(a, b)| a.hypot(*b)).fold(0.0, f64::max),
                peak_abs_uy: uy.iter().map(|v| v.abs()).fold(0.0, f64::max),
            }
        })
        .collect();
    let mut summary = Summary {
        case: prep.case.name.clone(),
        integrator: method.name().to_string(),
        status: status.to_string(),
        message: error.as_ref().map(|e| e.to_string()),
        dt: sim.settings().time.dt,
        t_end: sim.settings().time.t_end,
        steps: sim.step(),
        t_reached: sim.state().t,
        nodes: node_counts(model),
        dofs,
        bonds: BondCounts {
            initial: model.bonds.len(),
            broken: sim.broken_bonds(),
            rechecks: sim.rechecks(),
            acceleration_evaluations: sim.acceleration_evaluations(),
        },
        solver: SolverSummary {
            backend: sim.backend_name().to_string(),
            factorizations: stats.factorizations,
            low_rank_updates: stats.low_rank_updates,
            low_rank_s: stats.update_s,
            break_refactors: sim.break_refactors(),
            break_refactored_bonds: sim.break_refactored_bonds(),
            symbolic_analyses: stats.symbolic_analyses,
            solves: stats.solves,
            factor_nnz: stats.factor_nnz,
            refinement_steps: stats.refinement_steps,
            probe_backward_error: stats.probe_backward_error,
        },
        timing_s: Timing {
            setup: prep.setup_s,
            bem_matrices: bem_matrices_s,
            bem_stages: BemStages {
                h_g: bem_stages_s[0],
                rim: bem_stages_s[1],
                condensation: bem_stages_s[2],
            },
            assembly: prep.assembly_s,
            factorization: stats.analyze_s + stats.factor_s,
            stepping,
            total: 0.0,
            us_per_node_step: 1e6 * stepping / (model.n_real.max(1) as f64 * sim.step().max(1) as f64),
        },
        probes,
        energy,
        stable_step: sim.stable,
        crack: if fracture {
            tracker.summary(&model.nodes, &sim.damage(), sim.first_break_time())
        } else {
            CrackSummary::default()
        },
    };
    if fracture {
        let p = opts.out.join("crack.csv");
        crate::crack::write_csv(&p, &tracker).map_err(|e| Error::io(&p, e))?;
    }
    if prep.case.output.plots {
        plot_history(&opts.out.join("plots"), &prep.case.name, method.name(), &history)?;
    }
    summary.timing_s.total = t_total.elapsed().as_secs_f64() + prep.setup_s + prep.assembly_s + bem_matrices_s;
    write_json(&opts.out.join("summary.json"), &summary)?;
    Ok(RunReport {
        summary,
        history,
        error,
    })
}

/// Fills the global displacement and velocity vectors of the current state.
fn field_vectors(model: &Model, sim: &Simulation<'_>, u_all: &mut [f64], v_all: &mut [f64]) {
    model.expand_into(&sim.state().u, sim.state().t, u_all);
    v_all.fill(0.0);
    for (k, &g) in model.dofs.global_of.iter().enumerate() {
        v_all[g] = sim.state().v[k];
    }
    for p in &model.dofs.prescribed {
        v_all[p.dof] = model.prescribed_velocity(p, sim.state().t);
    }
}

/// Writes one VTU of the real nodes: displacement, velocity, damage, region.
pub fn write_field_vtu(path: &Path, model: &Model, u_all: &[f64], v_all: &[f64], damage: &[f64]) -> Result<(), Error> {
    let n = model.n_real;
    let points: Vec<[f64; 2]> = model.nodes[..n].iter().map(|p| p.to_array()).collect();
    let region: Vec<i32> = model.region_of[..n].to_vec();
    write_vtu(
        path,
        &points,
        &[
            PointData {
                name: "displacement",
                components: 2,
                values: &u_all[..2 * n],
            },
            PointData {
                name: "velocity",
                components: 2,
                values: &v_all[..2 * n],
            },
            PointData {
                name: "damage",
                components: 1,
                values: damage,
            },
        ],
        &[IntData {
            name: "region",
            values: &region,
        }],
    )
    .map_err(|e| Error::io(path, e))
}

/// `plots/history.png`: ux and uy of every probe over time.
pub fn plot_history(dir: &Path, case: &str, method: &str, h: &History) -> Result<(), Error> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let cols: Vec<Vec<f64>> = (0..h.columns.len()).map(|c| h.column(c)).collect();
    let panel = |comp: &str| LinePlot {
        title: format!("{case} ({method}): {comp} at the probes"),
        x_label: "t [s]".into(),
        y_label: format!("{comp} [m]"),
        series: h
            .columns
            .iter()
            .enumerate()
            .filter(|(_, name)| name.ends_with(comp))
            .map(|(c, name)| Series {
                label: name.clone(),
                x: &h.t,
                y: &cols[c],
            })
            .collect(),
    };
    let path = dir.join("history.png");
    plot_panels(&path, &[panel("uy"), panel("ux")], (1000, 900))
        .map_err(|e| Error::io(&path, std::io::Error::other(e.to_string())))
}

/// Writes pretty JSON atomically.
pub fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<(), Error> {
    let text = serde_json::to_string_pretty(value).expect("serializable");
    crate::output::atomic::write_atomic(path, format!("{text}\n").as_bytes()).map_err(|e| Error::io(path, e))
}

/// A progress bar on stderr that appears only on a terminal, only after the
/// run has lasted a second, and never with `--quiet`.
struct Progress {
    bar: Option<ProgressBar>,
    shown: bool,
}

fn progress_bar(n_steps: usize, quiet: bool) -> Progress {
    let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
        let bar = ProgressBar::with_draw_target(Some(n_steps as u64), ProgressDrawTarget::hidden());
        bar.set_style(
            ProgressStyle::with_template("{bar:40} step {pos}/{len}  {msg}  ETA {eta}").expect("valid template"),
        );
        bar
    });
    Progress { bar, shown: false }
}

impl Progress {
    fn tick(&mut self, step: usize, t: f64, elapsed: f64) {
        let Some(bar) = &self.bar else { return };
        if !self.shown && elapsed > 1.0 {
            bar.set_draw_target(ProgressDrawTarget::stderr());
            self.shown = true;
        }
        bar.set_position(step as u64);
        bar.set_message(format!("t = {t:.4e} s  broken bonds 0"));
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
