//! Regression: rerun the short cases listed in a manifest and compare their
//! probe histories with the stored ones (SPEC §5). `--bless` rewrites the
//! stored files and says, for each, how much it changed — a changed history
//! is never re-blessed silently.
//!
//! Manifest (`tests/reference/manifest.toml`), paths relative to the
//! current directory (the repository root):
//! ```toml
//! [[case]]
//! file = "cases/cantilever/pd_only_transient_short.toml"
//! history = "tests/reference/pd_only_transient_short.csv"
//! tolerance = 1e-9   # max |Δ| relative to the largest peak |value| of all columns
//! reason = "why that tolerance"
//! ```

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::{Error, InputError};
use crate::output::history::History;
use crate::run::{run, Prepared, RunOptions};

/// The manifest.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// The regression cases.
    #[serde(rename = "case")]
    pub cases: Vec<ManifestEntry>,
}

/// One regression case.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManifestEntry {
    /// Case file.
    pub file: PathBuf,
    /// Stored history.
    pub history: PathBuf,
    /// Allowed max |difference| relative to the largest peak of all columns.
    pub tolerance: f64,
    /// Why the tolerance is that size.
    pub reason: String,
}

/// Options of `bempd regress`.
pub struct RegressOptions {
    /// Manifest path.
    pub manifest: PathBuf,
    /// Rewrite the stored histories.
    pub bless: bool,
    /// Where reruns write.
    pub out: PathBuf,
    /// No progress bars.
    pub quiet: bool,
}

/// Outcome of comparing one history with its reference.
#[derive(Debug, Clone)]
pub struct Comparison {
    /// Largest |difference| of a displacement column / the largest peak
    /// |value| of the displacement columns; infinite when a count
    /// (`broken_bonds`) differs.
    pub max_rel: f64,
    /// The column where it occurs.
    pub column: String,
    /// Structural mismatch (times, columns), if any.
    pub structure: Option<String>,
}

/// The history column of broken-bond counts.
pub const BROKEN_BONDS: &str = "broken_bonds";

/// Compares `new` with `reference` column by column: displacements
/// relative to the largest displacement peak, counts exactly.
pub fn compare_histories(new: &History, reference: &History) -> Comparison {
    if new.columns != reference.columns {
        return Comparison {
            max_rel: f64::INFINITY,
            column: String::new(),
            structure: Some(format!("columns {:?} vs stored {:?}", new.columns, reference.columns)),
        };
    }
    if new.len() != reference.len() {
        return Comparison {
            max_rel: f64::INFINITY,
            column: String::new(),
            structure: Some(format!("{} rows vs stored {}", new.len(), reference.len())),
        };
    }
    if let Some(r) =
        (0..new.len()).find(|&r| (new.t[r] - reference.t[r]).abs() > 1e-12 * reference.t[r].abs().max(1e-300))
    {
        return Comparison {
            max_rel: f64::INFINITY,
            column: "t".into(),
            structure: Some(format!("row {r}: t = {} vs stored {}", new.t[r], reference.t[r])),
        };
    }
    // Displacements are measured against the largest peak of all
    // displacement columns: a column that is round-off noise (ux on the
    // neutral axis, ~1e-16 m) must not be compared relative to its own
    // noise level. Counts (`broken_bonds`) are not displacements: they
    // must match exactly, and they stay out of the displacement scale (a
    // count of 759 would otherwise let the displacements move by far more
    // than their own peak times the tolerance).
    let is_count = |name: &str| name == BROKEN_BONDS;
    let scale = reference
        .columns
        .iter()
        .enumerate()
        .filter(|(_, name)| !is_count(name))
        .flat_map(|(c, _)| reference.column(c))
        .map(f64::abs)
        .fold(0.0, f64::max);
    let mut worst = (0.0, String::new());
    for (c, name) in reference.columns.iter().enumerate() {
        let (a, b) = (new.column(c), reference.column(c));
        let diff = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        let rel = if is_count(name) {
            if diff == 0.0 {
                0.0
            } else {
                f64::INFINITY
            }
        } else if scale > 0.0 {
            diff / scale
        } else if diff > 0.0 {
            f64::INFINITY
        } else {
            0.0
        };
        if rel > worst.0 || rel.is_nan() {
            worst = (rel, name.clone());
        }
    }
    Comparison {
        max_rel: worst.0,
        column: worst.1,
        structure: None,
    }
}

/// Reads a manifest.
pub fn read_manifest(path: &Path) -> Result<Manifest, Error> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    toml::from_str(&text).map_err(|e| {
        InputError::new(
            path.display().to_string(),
            e.to_string().split_whitespace().collect::<Vec<_>>().join(" "),
        )
        .into()
    })
}

/// Reruns every case of the manifest; returns true when all match (or were
/// blessed).
pub fn regress(opts: &RegressOptions) -> Result<bool, Error> {
    let manifest = read_manifest(&opts.manifest)?;
    let mut all_ok = true;
    for entry in &manifest.cases {
        let prep = Prepared::from_file(&entry.file)?;
        let settings = prep.settings(None, None, None, None);
        let out = opts.out.join(&prep.case.name);
        let report = run(
            &prep,
            settings,
            &RunOptions {
                out,
                quiet: opts.quiet,
                stop: None,
                dump_matrices: None,
            },
        )?;
        if let Some(e) = report.error {
            return Err(e);
        }
        let stored = if entry.history.exists() {
            Some(History::read_csv(&entry.history)?)
        } else {
            None
        };
        let cmp = stored.as_ref().map(|s| compare_histories(&report.history, s));
        let ok = cmp
            .as_ref()
            .is_some_and(|c| c.structure.is_none() && c.max_rel <= entry.tolerance);
        let what = match &cmp {
            None => "no stored history".to_string(),
            Some(c) => match &c.structure {
                Some(s) => format!("structure differs: {s}"),
                None => format!(
                    "max rel. difference {:.3e}{}, tolerance {:.1e}",
                    c.max_rel,
                    if c.column.is_empty() {
                        String::new()
                    } else {
                        format!(" (column {})", c.column)
                    },
                    entry.tolerance
                ),
            },
        };
        if opts.bless {
            if let Some(dir) = entry.history.parent() {
                std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
            }
            report.history.write_csv(&entry.history)?;
            println!(
                "BLESSED {}: {} -> rewrote {}",
                prep.case.name,
                what,
                entry.history.display()
            );
        } else {
            println!("{} {}: {}", if ok { "ok  " } else { "FAIL" }, prep.case.name, what);
            all_ok &= ok;
        }
    }
    Ok(all_ok)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn history(rows: &[[f64; 3]]) -> History {
        let mut h = History::for_probes(["A"]);
        h.columns.push(BROKEN_BONDS.into());
        for (k, r) in rows.iter().enumerate() {
            h.push(k as f64, r);
        }
        h
    }

    #[test]
    fn displacements_are_scaled_by_their_own_peak_and_counts_must_match() {
        // displacement peak 2e-3 m; 700 broken bonds
        let stored = history(&[[1e-3, -2e-3, 0.0], [5e-4, 1e-3, 700.0]]);
        // 2e-9 m off: 1e-6 of the displacement peak, not of the count
        let moved = history(&[[1e-3 + 2e-9, -2e-3, 0.0], [5e-4, 1e-3, 700.0]]);
        let c = compare_histories(&moved, &stored);
        assert!((c.max_rel - 1e-6).abs() < 1e-12, "{c:?}");
        assert_eq!(c.column, "A.ux");
        // one bond more: a different history, however small the tolerance
        let broke = history(&[[1e-3, -2e-3, 0.0], [5e-4, 1e-3, 701.0]]);
        let c = compare_histories(&broke, &stored);
        assert_eq!((c.max_rel, c.column.as_str()), (f64::INFINITY, BROKEN_BONDS));
        assert_eq!(compare_histories(&stored, &stored).max_rel, 0.0);
    }
}
