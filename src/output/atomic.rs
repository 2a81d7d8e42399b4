//! Atomic file replacement: write to a temporary sibling, rename.
//!
//! A reader (ParaView, a plotting script, a restarted run) never sees a
//! half-written output file: it sees either the previous complete file or the
//! new complete file. The temporary file lives in the same directory as the
//! target so that the final `rename` stays on one file system (where POSIX
//! guarantees it is atomic).
//!
//! Nothing is fsynced. The rename is atomic for every reader and for a run
//! that is killed or interrupted (the page cache outlives the process, so
//! the history written at the last checkpoint stays whole); what an fsync
//! of each file and its directory adds is durability across a power loss
//! or a kernel crash, which the output contract does not ask (SPEC §3.2).
//! It cost a wait on the disk per file: the two-subdomain cantilever's run
//! (25 files) took 0.096 s of wall and 0.092 s of CPU with it, 0.088 and
//! 0.089 s without (medians of 10 alternating runs, PERFORMANCE.md §1). Its name is `.{file}.tmp.{pid}.{n}`, hidden on
//! Unix, with `n` a per-process counter so that threads writing the same
//! target do not collide.
//!
//! The replacement file gets default permissions for a newly created file;
//! the permissions of a file it replaces are not carried over.

use std::ffi::OsString;
use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Per-process counter making temporary names unique across threads.
static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// How many names to try before giving up when temporary files already exist
/// (left over from a crashed process that had the same pid, for instance).
const MAX_NAME_ATTEMPTS: u32 = 64;

/// Writes `bytes` to `path` atomically.
///
/// The data goes to a temporary file in the same directory, which is then
/// renamed over `path`. On error the temporary
/// file is removed and any previous file at `path` is left untouched.
///
/// # Errors
/// Any I/O error from creating, writing or renaming the temporary file;
/// `InvalidInput` if `path` has no file-name component.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// Streams data to `path` atomically through a buffered writer.
///
/// `f` receives a [`BufWriter`] on a temporary file in the same directory as
/// `path`. If `f` succeeds, the buffer is flushed and the file renamed over
/// `path`. If `f` (or any later step) fails, the temporary
/// file is removed, the error is returned and the previous file at `path`, if
/// any, is left untouched.
///
/// # Errors
/// The error returned by `f`, or any I/O error from creating, flushing or
/// renaming the temporary file; `InvalidInput` if `path` has no
/// file-name component.
pub fn write_atomic_with(path: &Path, f: impl FnOnce(&mut dyn Write) -> io::Result<()>) -> io::Result<()> {
    let (tmp_path, file) = create_temp_sibling(path)?;
    let result = write_and_flush(file, f).and_then(|()| commit_temp(&tmp_path, path));
    if result.is_err() {
        // Best effort: the original error is more useful than a cleanup error.
        let _ = fs::remove_file(&tmp_path);
    }
    result
}

/// Runs `f` on a buffered writer over `file`, then flushes it.
fn write_and_flush(file: File, f: impl FnOnce(&mut dyn Write) -> io::Result<()>) -> io::Result<()> {
    let mut writer = BufWriter::new(file);
    f(&mut writer)?;
    writer.into_inner().map_err(|e| e.into_error())?;
    Ok(())
}

/// Returns a fresh temporary path next to `path`, named
/// `.{file}.tmp.{pid}.{n}`, without creating it.
pub(crate) fn temp_sibling_path(path: &Path) -> io::Result<PathBuf> {
    let file_name = path.file_name().ok_or_else(|| {
        io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("output path {} has no file name", path.display()),
        )
    })?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
    let mut name = OsString::from(".");
    name.push(file_name);
    name.push(format!(".tmp.{}.{}", std::process::id(), n));
    Ok(dir.join(name))
}

/// Creates (exclusively) a new temporary file next to `path`.
fn create_temp_sibling(path: &Path) -> io::Result<(PathBuf, File)> {
    let mut last_err = None;
    for _ in 0..MAX_NAME_ATTEMPTS {
        let tmp = temp_sibling_path(path)?;
        match OpenOptions::new().write(true).create_new(true).open(&tmp) {
            Ok(file) => return Ok((tmp, file)),
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => last_err = Some(e),
            Err(e) => return Err(e),
        }
    }
    Err(last_err.unwrap_or_else(|| io::Error::other("could not create a temporary file")))
}

/// Renames the complete temporary file `tmp` over `path`.
///
/// The caller is responsible for having written `tmp` whole and for
/// removing it if this fails.
pub(crate) fn commit_temp(tmp: &Path, path: &Path) -> io::Result<()> {
    fs::rename(tmp, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh, empty directory unique to this test and process.
    fn scratch_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("bempd-atomic-{}-{}", name, std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).expect("create scratch dir");
        dir
    }

    fn entries(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = fs::read_dir(dir)
            .expect("read_dir")
            .map(|e| e.expect("dir entry").file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn write_atomic_writes_content_and_leaves_no_temp_files() {
        let dir = scratch_dir("content");
        let path = dir.join("out.txt");
        write_atomic(&path, b"hello\n").expect("first write");
        assert_eq!(fs::read(&path).expect("read"), b"hello\n");
        // Overwrite an existing file.
        write_atomic(&path, b"second version").expect("second write");
        assert_eq!(fs::read(&path).expect("read"), b"second version");
        assert_eq!(entries(&dir), vec!["out.txt".to_string()]);
        fs::remove_dir_all(&dir).expect("cleanup");
    }

    #[test]
    fn write_atomic_with_streams_through_buffer() {
        let dir = scratch_dir("stream");
        let path = dir.join("big.dat");
        write_atomic_with(&path, |w| {
            for i in 0..10_000 {
                writeln!(w, "{i}")?;
            }
            Ok(())
        })
        .expect("streamed write");
        let text = fs::read_to_string(&path).expect("read");
        assert_eq!(text.lines().count(), 10_000);
        assert_eq!(text.lines().last(), Some("9999"));
        assert_eq!(entries(&dir), vec!["big.dat".to_string()]);
        fs::remove_dir_all(&dir).expect("cleanup");
    }

    #[test]
    fn failed_writer_keeps_old_file_and_removes_temp() {
        let dir = scratch_dir("failure");
        let path = dir.join("state.json");
        write_atomic(&path, b"old complete content").expect("initial write");
        let err = write_atomic_with(&path, |w| {
            // Enough data to spill out of the BufWriter into the temp file.
            w.write_all(&vec![b'x'; 100_000])?;
            Err(io::Error::other("simulated failure"))
        })
        .expect_err("writer failure must propagate");
        assert_eq!(err.to_string(), "simulated failure");
        assert_eq!(fs::read(&path).expect("read"), b"old complete content");
        assert_eq!(entries(&dir), vec!["state.json".to_string()]);
        fs::remove_dir_all(&dir).expect("cleanup");
    }

    #[test]
    fn failed_writer_without_old_file_creates_nothing() {
        let dir = scratch_dir("failure-new");
        let path = dir.join("never.txt");
        write_atomic_with(&path, |w| {
            w.write_all(b"partial")?;
            Err(io::Error::other("boom"))
        })
        .expect_err("must fail");
        assert!(entries(&dir).is_empty());
        fs::remove_dir_all(&dir).expect("cleanup");
    }

    #[test]
    fn missing_directory_is_an_error() {
        let dir = scratch_dir("missing");
        let path = dir.join("no/such/dir/out.txt");
        let err = write_atomic(&path, b"x").expect_err("must fail");
        assert_eq!(err.kind(), io::ErrorKind::NotFound);
        fs::remove_dir_all(&dir).expect("cleanup");
    }

    #[test]
    fn path_without_file_name_is_invalid_input() {
        let err = write_atomic(Path::new("/"), b"x").expect_err("must fail");
        assert_eq!(err.kind(), io::ErrorKind::InvalidInput);
    }

    #[test]
    fn temp_names_are_hidden_siblings_and_unique() {
        let a = temp_sibling_path(Path::new("dir/file.vtu")).expect("name");
        let b = temp_sibling_path(Path::new("dir/file.vtu")).expect("name");
        assert_eq!(a.parent(), Some(Path::new("dir")));
        let a_name = a.file_name().expect("name").to_string_lossy().into_owned();
        let b_name = b.file_name().expect("name").to_string_lossy().into_owned();
        let prefix = format!(".file.vtu.tmp.{}.", std::process::id());
        assert!(a_name.starts_with(&prefix), "{a_name}");
        assert!(b_name.starts_with(&prefix), "{b_name}");
        assert_ne!(a_name, b_name);
        let bare = temp_sibling_path(Path::new("file.txt")).expect("name");
        assert_eq!(bare.parent(), Some(Path::new(".")));
    }
}
