//! Outputs: atomic file writes, probe histories (CSV), the run summary
//! (JSON), VTU fields with a PVD index for ParaView, PNG plots, and the
//! Matrix Market export of M, K and K*.

pub mod atomic;
pub mod history;
pub mod mtx;
pub mod plot;
pub mod summary;
pub mod vtu;

use std::io;
use std::path::Path;

/// Removes the files of an earlier run's numbered series from `dir`: those
/// named `prefix`, digits, `suffix` (`field_000500.vtu`), and no other. A
/// run writes its series afresh, so none of an earlier run's steps is left
/// among its own (a run of fewer steps would leave the rest, which the
/// folder's viewers would load with it), and each file is created rather
/// than renamed over an old one: ext4 writes a replaced file's data back
/// at the rename, where a new file's waits for the flusher (on the
/// machine of PERFORMANCE.md, 21 files of 14 KB written from Python took
/// 3.5 ms of CPU renamed over old ones, 1.9 ms with the old ones removed
/// first). A missing folder holds none. Returns the number removed.
pub fn remove_series(dir: &Path, prefix: &str, suffix: &str) -> io::Result<usize> {
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(0),
        Err(e) => return Err(e),
    };
    let mut removed = 0;
    for entry in entries {
        let entry = entry?;
        let name = entry.file_name();
        let Some(name) = name.to_str() else { continue };
        let digits = name.strip_prefix(prefix).and_then(|r| r.strip_suffix(suffix));
        if digits.is_some_and(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()))
            && entry.file_type()?.is_file()
        {
            std::fs::remove_file(entry.path())?;
            removed += 1;
        }
    }
    Ok(removed)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Only `prefix`, digits, `suffix` goes: not other names, not a name
    /// with no digits or other characters among them, not a folder.
    #[test]
    fn remove_series_removes_the_numbered_files_alone() {
        let dir = std::env::temp_dir().join(format!("bempd-series-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("field_000007.vtu")).unwrap();
        let gone = ["field_000000.vtu", "field_123456.vtu", "field_1.vtu"];
        let kept = [
            "field_.vtu",
            "field_00a0.vtu",
            "field_000001.vtu.bak",
            "fields.pvd",
            "my_field_000001.vtu",
        ];
        for f in gone.iter().chain(&kept) {
            std::fs::write(dir.join(f), "x").unwrap();
        }
        assert_eq!(remove_series(&dir, "field_", ".vtu").unwrap(), gone.len());
        for f in gone {
            assert!(!dir.join(f).exists(), "{f}");
        }
        for f in kept {
            assert!(dir.join(f).exists(), "{f}");
        }
        assert!(dir.join("field_000007.vtu").is_dir());
        assert_eq!(remove_series(&dir.join("none"), "field_", ".vtu").unwrap(), 0);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
