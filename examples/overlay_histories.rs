//! Overlays one column of several `history.csv` files in a PNG and prints
//! the RMS difference of each to the first, relative to the first's peak.
//!
//! `cargo run --release --example overlay_histories -- OUT.png COLUMN LABEL=history.csv ...`

use std::path::Path;

use bempd::output::history::History;
use bempd::output::plot::{plot_lines, LinePlot, Series};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 3 {
        eprintln!("usage: overlay_histories OUT.png COLUMN LABEL=history.csv [LABEL=history.csv ...]");
        std::process::exit(2);
    }
    let (out, column) = (&args[0], &args[1]);
    let mut runs = Vec::new();
    for spec in &args[2..] {
        let (label, path) = spec.split_once('=').unwrap_or((spec, spec));
        let h = History::read_csv(Path::new(path)).unwrap_or_else(|e| {
            eprintln!("error: {e}");
            std::process::exit(2)
        });
        let c = h.column_index(column).unwrap_or_else(|| {
            eprintln!("error: {path} has no column {column}");
            std::process::exit(2)
        });
        runs.push((label.to_string(), h, c));
    }
    let (_, href, cref) = &runs[0];
    let peak = href.column(*cref).iter().map(|v| v.abs()).fold(0.0, f64::max);
    let t_end = runs
        .iter()
        .map(|(_, h, _)| *h.t.last().unwrap_or(&0.0))
        .fold(f64::INFINITY, f64::min);
    for (label, h, c) in &runs[1..] {
        let (mut sum, mut n) = (0.0, 0);
        for &t in href.t.iter().filter(|&&t| t <= t_end) {
            let d = h.interpolate(*c, t) - href.interpolate(*cref, t);
            sum += d * d;
            n += 1;
        }
        let rms = (sum / n.max(1) as f64).sqrt();
        let pk = h.column(*c).iter().map(|v| v.abs()).fold(0.0, f64::max);
        println!(
            "{label}: peak |{column}| = {pk:.4e} m ({:+.2} % vs {}), RMS difference to {} over 0-{t_end} s = {rms:.3e} m ({:.2} % of its peak)",
            100.0 * (pk / peak - 1.0),
            runs[0].0,
            runs[0].0,
            100.0 * rms / peak
        );
    }
    let cols: Vec<Vec<f64>> = runs.iter().map(|(_, h, c)| h.column(*c)).collect();
    let plot = LinePlot {
        title: column.to_string(),
        x_label: "t [s]".into(),
        y_label: format!("{column} [m]"),
        series: runs
            .iter()
            .zip(&cols)
            .map(|((label, h, _), y)| Series {
                label: label.clone(),
                x: &h.t,
                y,
            })
            .collect(),
    };
    plot_lines(Path::new(out), &plot, (1100, 500)).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(1)
    });
}
