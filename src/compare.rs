//! `bempd compare`: one case, several integrators, one table.
//!
//! Each integrator runs into its own folder `<out>/<integrator>/`. An
//! explicit scheme whose stable step is below the case's Δt runs at 0.9× its
//! stable step, and the `dt` column shows the step it used. A scheme that
//! diverges gets a row saying so (with the step and time), not a crash.
//! `compare.csv` columns: integrator, status, dt, steps, wall_s,
//! factorizations, then per probe the peak |u| and the RMS difference of
//! the displacement vector to the first listed integrator that completed
//! (absolute, m, and relative to that integrator's peak |u|), on its time
//! points.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use crate::case::Backend;
use crate::error::Error;
use crate::integrate::Method;
use crate::output::atomic::write_atomic;
use crate::output::history::History;
use crate::output::plot::{plot_panels, LinePlot, Series};
use crate::run::{run, Prepared, RunOptions};
use crate::simulation::{mass_solver, stable_step};

/// Options of a comparison.
pub struct CompareOptions<'a> {
    /// Integrators, the first is the reference for the differences.
    pub methods: Vec<Method>,
    /// Time step override, s (explicit schemes still drop to 0.9 of their
    /// stable step when it is larger).
    pub dt: Option<f64>,
    /// End time override, s.
    pub t_end: Option<f64>,
    /// Backend override.
    pub backend: Option<Backend>,
    /// Output folder.
    pub out: PathBuf,
    /// No progress bars.
    pub quiet: bool,
    /// Ctrl-C flag.
    pub stop: Option<&'a AtomicBool>,
}

struct Row {
    method: Method,
    status: String,
    dt: f64,
    steps: usize,
    wall_s: f64,
    factorizations: usize,
    history: Option<History>,
}

/// Runs the comparison and returns the table as text (also written as
/// `compare.csv`, with the overlay plot `compare.png`).
pub fn compare(prep: &Prepared, opts: &CompareOptions) -> Result<String, Error> {
    let mut rows = Vec::new();
    let case_dt = opts.dt.unwrap_or(prep.case.time.dt);
    for &method in &opts.methods {
        let mut settings = prep.settings(Some(method), Some(case_dt), opts.t_end, opts.backend);
        if method.is_explicit() {
            let mut mass = mass_solver(&prep.system, settings.solver(), prep.system.kind(), false)?;
            let st = stable_step(&prep.system, &mut mass)?;
            let limit = st.dt_damped(crate::integrate::Damping::of(&settings.time));
            if case_dt > limit {
                settings.time.dt = 0.9 * limit;
            }
        }
        let dt = settings.time.dt;
        let t0 = Instant::now();
        let result = run(
            prep,
            settings,
            &RunOptions {
                out: opts.out.join(method.name()),
                quiet: opts.quiet,
                stop: opts.stop,
                dump_matrices: None,
            },
        );
        let wall_s = t0.elapsed().as_secs_f64();
        let row = match result {
            Ok(rep) => Row {
                method,
                status: match &rep.error {
                    None => "completed".into(),
                    Some(e @ Error::Interrupted { .. }) => {
                        return Err(Error::Interrupted {
                            step: match e {
                                Error::Interrupted { step, .. } => *step,
                                _ => 0,
                            },
                            time: rep.summary.t_reached,
                        })
                    }
                    Some(e) => e.to_string(),
                },
                dt,
                steps: rep.summary.steps,
                wall_s,
                factorizations: rep.summary.solver.factorizations,
                history: Some(rep.history),
            },
            Err(e @ Error::Input(_)) => return Err(e),
            Err(e) => Row {
                method,
                status: e.to_string(),
                dt,
                steps: 0,
                wall_s,
                factorizations: 0,
                history: None,
            },
        };
        rows.push(row);
    }
    let probes: Vec<String> = prep.model.probes.iter().map(|p| p.name.clone()).collect();
    let text = write_table(opts, &rows, &probes)?;
    plot_overlay(opts, &rows, &probes, &prep.case.name)?;
    Ok(text)
}

fn peak(h: &History, k: usize) -> f64 {
    let (ux, uy) = (h.column(2 * k), h.column(2 * k + 1));
    ux.iter().zip(&uy).map(|(a, b)| a.hypot(*b)).fold(0.0, f64::max)
}

/// RMS over `reference`'s times of |u − u_ref| at probe k.
fn rms_diff(h: &History, reference: &History, k: usize) -> f64 {
    let n = reference.len();
    let mut sum = 0.0;
    for r in 0..n {
        let t = reference.t[r];
        let dx = h.interpolate(2 * k, t) - reference.interpolate(2 * k, t);
        let dy = h.interpolate(2 * k + 1, t) - reference.interpolate(2 * k + 1, t);
        sum += dx * dx + dy * dy;
    }
    (sum / n.max(1) as f64).sqrt()
}

fn write_table(opts: &CompareOptions, rows: &[Row], probes: &[String]) -> Result<String, Error> {
    // The first listed integrator that completed is the reference (a
    // diverged run makes no reference).
    let reference = rows
        .iter()
        .find(|r| r.status == "completed")
        .and_then(|r| r.history.as_ref());
    let mut csv = String::from("integrator,status,dt,steps,wall_s,factorizations");
    for p in probes {
        let _ = write!(csv, ",{p}.peak_u,{p}.rms_diff,{p}.rms_diff_rel");
    }
    csv.push('\n');
    let mut text = String::new();
    let _ = writeln!(
        text,
        "{:<18} {:>11} {:>7} {:>8} {:>4}  per probe: peak |u| [m], RMS diff to first (rel. to its peak)",
        "integrator", "dt [s]", "steps", "wall [s]", "fact"
    );
    for r in rows {
        let status = r.status.replace(',', ";");
        let _ = write!(
            csv,
            "{},{},{:e},{},{:.6},{}",
            r.method, status, r.dt, r.steps, r.wall_s, r.factorizations
        );
        let _ = write!(
            text,
            "{:<18} {:>11.4e} {:>7} {:>8.3} {:>4} ",
            r.method.name(),
            r.dt,
            r.steps,
            r.wall_s,
            r.factorizations
        );
        for (k, p) in probes.iter().enumerate() {
            match (&r.history, reference) {
                (Some(h), Some(href)) if r.status == "completed" => {
                    let (pk, d) = (peak(h, k), rms_diff(h, href, k));
                    let rel = d / peak(href, k).max(f64::MIN_POSITIVE);
                    let _ = write!(csv, ",{pk:e},{d:e},{rel:e}");
                    let _ = write!(text, " {p}: {pk:.4e}, {d:.3e} ({:.2}%)", 100.0 * rel);
                }
                _ => {
                    csv.push_str(",,,");
                }
            }
        }
        if r.status != "completed" {
            let _ = write!(text, "  [{}]", r.status);
        }
        csv.push('\n');
        text.push('\n');
    }
    std::fs::create_dir_all(&opts.out).map_err(|e| Error::io(&opts.out, e))?;
    let path = opts.out.join("compare.csv");
    write_atomic(&path, csv.as_bytes()).map_err(|e| Error::io(&path, e))?;
    Ok(text)
}

fn plot_overlay(opts: &CompareOptions, rows: &[Row], probes: &[String], case: &str) -> Result<(), Error> {
    let cols: Vec<(String, &History, Vec<Vec<f64>>)> = rows
        .iter()
        .filter_map(|r| {
            r.history.as_ref().map(|h| {
                let c = (0..probes.len()).map(|k| h.column(2 * k + 1)).collect();
                (r.method.name().to_string(), h, c)
            })
        })
        .collect();
    let panels: Vec<LinePlot> = probes
        .iter()
        .enumerate()
        .map(|(k, p)| LinePlot {
            title: format!("{case}: uy at {p}"),
            x_label: "t [s]".into(),
            y_label: "uy [m]".into(),
            series: cols
                .iter()
                .map(|(name, h, c)| Series {
                    label: name.clone(),
                    x: &h.t,
                    y: &c[k],
                })
                .collect(),
        })
        .collect();
    if panels.is_empty() {
        return Ok(());
    }
    let path = opts.out.join("compare.png");
    plot_panels(&path, &panels, (1100, 450 * panels.len() as u32))
        .map_err(|e| Error::io(&path, std::io::Error::other(e.to_string())))
}
