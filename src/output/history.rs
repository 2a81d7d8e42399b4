//! Probe histories: `history.csv` with header `t,<probe>.ux,<probe>.uy,...`,
//! one row per recorded step, and reading it back (regression, compare).

use std::path::Path;

use super::atomic::write_atomic_with;
use crate::error::Error;

/// A table of probe displacements over time.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct History {
    /// Column names after `t`.
    pub columns: Vec<String>,
    /// Times, s.
    pub t: Vec<f64>,
    /// Row-major values, `columns.len()` per row, m.
    pub values: Vec<f64>,
}

impl History {
    /// An empty history with columns `<probe>.ux, <probe>.uy` per probe.
    pub fn for_probes<'a>(names: impl IntoIterator<Item = &'a str>) -> Self {
        let columns = names
            .into_iter()
            .flat_map(|n| [format!("{n}.ux"), format!("{n}.uy")])
            .collect();
        Self {
            columns,
            ..Default::default()
        }
    }

    /// Appends a row.
    pub fn push(&mut self, t: f64, row: &[f64]) {
        debug_assert_eq!(row.len(), self.columns.len());
        self.t.push(t);
        self.values.extend_from_slice(row);
    }

    /// Makes room for `rows` more rows.
    pub fn reserve(&mut self, rows: usize) {
        self.t.reserve(rows);
        self.values.reserve(rows * self.columns.len());
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// True with no rows.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Values of column `c` over time.
    pub fn column(&self, c: usize) -> Vec<f64> {
        let w = self.columns.len();
        (0..self.len()).map(|r| self.values[r * w + c]).collect()
    }

    /// Index of a named column.
    pub fn column_index(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// Linear interpolation of column `c` at time `t` (clamped at the ends).
    pub fn interpolate(&self, c: usize, t: f64) -> f64 {
        let w = self.columns.len();
        let n = self.len();
        if n == 0 {
            return f64::NAN;
        }
        if t <= self.t[0] {
            return self.values[c];
        }
        if t >= self.t[n - 1] {
            return self.values[(n - 1) * w + c];
        }
        let k = self.t.partition_point(|&s| s <= t);
        let (t0, t1) = (self.t[k - 1], self.t[k]);
        let (v0, v1) = (self.values[(k - 1) * w + c], self.values[k * w + c]);
        v0 + (v1 - v0) * (t - t0) / (t1 - t0)
    }

    /// Writes the CSV atomically (round-trip precision).
    pub fn write_csv(&self, path: &Path) -> Result<(), Error> {
        write_atomic_with(path, |w| {
            let mut csv = csv::Writer::from_writer(w);
            let mut header = vec!["t".to_string()];
            header.extend(self.columns.iter().cloned());
            csv.write_record(&header)?;
            let width = self.columns.len();
            // shortest round-trip text by ryu (std's `{:e}` took 2.7x its
            // time; ryu writes `0.0015` where `{:e}` wrote `1.5e-3`, the
            // same f64 read back)
            let mut text = ryu::Buffer::new();
            for r in 0..self.len() {
                for &v in std::iter::once(&self.t[r]).chain(&self.values[r * width..(r + 1) * width]) {
                    csv.write_field(float_text(&mut text, v))?;
                }
                csv.write_record(None::<&[u8]>)?;
            }
            csv.flush()?;
            Ok(())
        })
        .map_err(|e| Error::io(path, e))
    }

    /// Reads a CSV written by [`History::write_csv`].
    pub fn read_csv(path: &Path) -> Result<Self, Error> {
        let bad = |m: String| Error::io(path, std::io::Error::new(std::io::ErrorKind::InvalidData, m));
        let mut rd = csv::Reader::from_path(path).map_err(|e| bad(e.to_string()))?;
        let header = rd.headers().map_err(|e| bad(e.to_string()))?.clone();
        if header.get(0) != Some("t") {
            return Err(bad("first column must be t".into()));
        }
        let mut h = History {
            columns: header.iter().skip(1).map(str::to_string).collect(),
            ..Default::default()
        };
        for (line, rec) in rd.records().enumerate() {
            let rec = rec.map_err(|e| bad(e.to_string()))?;
            let nums: Result<Vec<f64>, _> = rec.iter().map(str::parse::<f64>).collect();
            let nums = nums.map_err(|e| bad(format!("row {}: {e}", line + 2)))?;
            if nums.len() != h.columns.len() + 1 {
                return Err(bad(format!("row {} has {} fields", line + 2, nums.len())));
            }
            h.push(nums[0], &nums[1..]);
        }
        Ok(h)
    }
}

/// `v` as the shortest text that reads back as the same f64 (`NaN`, `inf`
/// and `-inf` for the non-finite values, as Rust parses them).
fn float_text(buf: &mut ryu::Buffer, v: f64) -> &str {
    if v.is_finite() {
        buf.format_finite(v)
    } else if v.is_nan() {
        "NaN"
    } else if v > 0.0 {
        "inf"
    } else {
        "-inf"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_round_trip_and_interpolation() {
        let dir = std::env::temp_dir().join(format!("bempd-history-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut h = History::for_probes(["A", "B"]);
        h.push(0.0, &[0.0, 0.0, 0.0, 0.0]);
        h.push(0.1, &[1.0 / 3.0, -2e-3, 5.0, f64::MIN_POSITIVE]);
        let p = dir.join("history.csv");
        h.write_csv(&p).unwrap();
        let back = History::read_csv(&p).unwrap();
        assert_eq!(back, h);
        assert_eq!(back.columns, ["A.ux", "A.uy", "B.ux", "B.uy"]);
        assert!((h.interpolate(2, 0.05) - 2.5).abs() < 1e-15);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
