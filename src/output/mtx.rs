//! Matrix Market export of the solved system (SPEC §2, `--dump-matrices`),
//! so that other solvers can be compared on exactly the matrices bempd
//! factors.
//!
//! The files hold the matrices on the free DOFs (Dirichlet DOFs eliminated,
//! node-major `[ux0, uy0, ux1, ...]` numbering of the free DOFs, BEM rows
//! scaled to forces as in [`crate::assembly`]): `M.mtx`, `K.mtx` and, for an
//! implicit integrator, `Kstar.mtx` = `c_M M + c_K K`. All three are stored on
//! the one pattern the assembly builds, explicit zeros included (M of a PD
//! model is diagonal but is written on K's pattern), so `K*` is the entrywise
//! combination of the other two. Values are written with Rust's shortest
//! round-trip formatting (`{:e}`), so reading them back gives the same bits.
//! The three files appear together or not at all: each is written to a
//! temporary sibling first, and the temporaries are renamed only when all
//! three are complete.

use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

use sprs::CsMat;

use crate::assembly::System;
use crate::error::InputError;
use crate::output::atomic::{commit_temp, temp_sibling_path};

/// The CLI option the errors of this module name.
const KEY: &str = "--dump-matrices";

/// Writes `a` (CSC) in Matrix Market coordinate format, `general` symmetry,
/// one line per stored entry, 1-based indices.
pub fn write_matrix_market_to(w: &mut dyn Write, a: &CsMat<f64>) -> io::Result<()> {
    writeln!(w, "%%MatrixMarket matrix coordinate real general")?;
    writeln!(w, "% written by bempd")?;
    writeln!(w, "{} {} {}", a.rows(), a.cols(), a.nnz())?;
    for (v, (r, c)) in a.iter() {
        writeln!(w, "{} {} {:e}", r + 1, c + 1, v)?;
    }
    Ok(())
}

/// Refuses a dump folder that cannot work, before anything runs: an existing
/// path that is not a folder, or one below a file. Creates nothing.
pub fn check_dump_dir(dir: &Path) -> Result<(), InputError> {
    if dir.as_os_str().is_empty() {
        return Err(InputError::new(KEY, "needs a folder name"));
    }
    if dir.exists() {
        return if dir.is_dir() {
            Ok(())
        } else {
            Err(InputError::new(
                KEY,
                format!("{} exists and is not a folder", dir.display()),
            ))
        };
    }
    // the nearest existing ancestor must be a folder
    let mut p = dir.parent();
    while let Some(a) = p {
        if a.as_os_str().is_empty() {
            break;
        }
        if a.exists() {
            if !a.is_dir() {
                return Err(InputError::new(
                    KEY,
                    format!("cannot create {}: {} is not a folder", dir.display(), a.display()),
                ));
            }
            break;
        }
        p = a.parent();
    }
    Ok(())
}

/// Writes `M.mtx`, `K.mtx` and (with `kstar = Some(coefficients)`)
/// `Kstar.mtx` into `dir`, creating it. Returns the files written. Every
/// failure is an input error naming `--dump-matrices`, and leaves none of the
/// three files behind (nor the folder, when this call created it).
pub fn dump_system(
    dir: &Path,
    sys: &System,
    kstar: Option<crate::integrate::Coefs>,
) -> Result<Vec<PathBuf>, InputError> {
    check_dump_dir(dir)?;
    let created = !dir.exists();
    std::fs::create_dir_all(dir).map_err(|e| InputError::new(KEY, format!("cannot create {}: {e}", dir.display())))?;
    let kstar_matrix = kstar.map(|c| sys.combination(c));
    let mut jobs: Vec<(&str, &CsMat<f64>)> = vec![("M.mtx", &sys.M), ("K.mtx", &sys.K)];
    if let Some(k) = &kstar_matrix {
        jobs.push(("Kstar.mtx", k));
    }
    let mut temps: Vec<(PathBuf, PathBuf)> = Vec::new();
    let mut committed = 0;
    let result = (|| -> Result<(), (PathBuf, io::Error)> {
        for (name, a) in &jobs {
            let path = dir.join(name);
            let tmp = temp_sibling_path(&path).map_err(|e| (path.clone(), e))?;
            temps.push((tmp.clone(), path.clone()));
            write_file(&tmp, a).map_err(|e| (path.clone(), e))?;
        }
        for (tmp, path) in &temps {
            commit_temp(tmp, path).map_err(|e| (path.clone(), e))?;
            committed += 1;
        }
        Ok(())
    })();
    match result {
        Ok(()) => Ok(temps.into_iter().map(|(_, p)| p).collect()),
        Err((path, e)) => {
            // the temporaries, and the files this call already renamed
            for (k, (tmp, path)) in temps.iter().enumerate() {
                let _ = std::fs::remove_file(tmp);
                if k < committed {
                    let _ = std::fs::remove_file(path);
                }
            }
            if created {
                let _ = std::fs::remove_dir(dir);
            }
            Err(InputError::new(KEY, format!("cannot write {}: {e}", path.display())))
        }
    }
}

fn write_file(path: &Path, a: &CsMat<f64>) -> io::Result<()> {
    let file = std::fs::OpenOptions::new().write(true).create_new(true).open(path)?;
    let mut w = BufWriter::new(file);
    write_matrix_market_to(&mut w, a)?;
    w.into_inner().map_err(|e| e.into_error())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_is_exact() {
        let mut tri = sprs::TriMat::new((3, 3));
        for (r, c, v) in [
            (0, 0, 4.0),
            (1, 0, -1.0 / 3.0),
            (2, 1, 1e-300),
            (2, 2, 6.02e23),
            (0, 2, 0.0),
        ] {
            tri.add_triplet(r, c, v);
        }
        let a: CsMat<f64> = tri.to_csc();
        let dir = std::env::temp_dir().join(format!("bempd-mtx-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.mtx");
        write_file(&p, &a).unwrap();
        let b: CsMat<f64> = sprs::io::read_matrix_market::<f64, usize, _>(&p).unwrap().to_csc();
        // the explicit zero stays a stored entry; every value comes back bit for bit
        assert_eq!(b.nnz(), 5);
        assert_eq!(a.indptr().raw_storage(), b.indptr().raw_storage());
        assert_eq!(a.indices(), b.indices());
        assert_eq!(a.data(), b.data());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_file_is_not_a_dump_folder() {
        let f = std::env::temp_dir().join(format!("bempd-mtx-file-{}", std::process::id()));
        std::fs::write(&f, b"x").unwrap();
        let e = check_dump_dir(&f).unwrap_err();
        assert_eq!(e.key, "--dump-matrices");
        assert!(check_dump_dir(&f.join("sub")).is_err());
        std::fs::remove_file(&f).unwrap();
    }
}
