//! Minimal VTK XML writers for 2D point clouds (`.vtu`) and time series
//! collections (`.pvd`), readable by ParaView.
//!
//! Each point becomes one `VTK_VERTEX` cell, so ParaView shows the cloud
//! directly (e.g. with the "Points" or "Point Gaussian" representation).
//! Everything is written in the ASCII format with full round-trip precision
//! for `f64` (the shortest text that reads back exactly, by `ryu`). Points are
//! written with `z = 0`; 2-component vector fields are padded to 3 components
//! with a zero `z` so that ParaView recognises them as vectors (glyphs,
//! "Warp By Vector", magnitude colouring).
//!
//! Values ParaView's ASCII reader cannot parse are handled explicitly:
//! non-finite values (NaN, ±inf) are rejected with `InvalidData`, because
//! the VTK ASCII parser stops at the first such token and the file would not
//! load; subnormal values (|v| < 2.2e-308) are written as signed zero,
//! because C++ stream extraction reports them as a range error.
//!
//! Files are written atomically through [`super::atomic::write_atomic_with`].

use std::io::{self, Write};
use std::path::Path;

use super::atomic::write_atomic_with;

/// A floating-point field sampled at every point.
#[derive(Debug, Clone, Copy)]
pub struct PointData<'a> {
    /// Array name shown in ParaView (XML special characters are escaped).
    pub name: &'a str,
    /// Components per point: 1 (scalar) or 2 (in-plane vector, written as a
    /// 3-component vector with `z = 0`).
    pub components: usize,
    /// Values, point-major: `values[i * components + c]` is component `c` at
    /// point `i`. Length must be `components * points.len()`. Units are the
    /// caller's (the solver's SI units).
    pub values: &'a [f64],
}

/// An integer field (flags, ids, damage states, ...) with one value per point.
#[derive(Debug, Clone, Copy)]
pub struct IntData<'a> {
    /// Array name shown in ParaView (XML special characters are escaped).
    pub name: &'a str,
    /// One value per point; length must be `points.len()`.
    pub values: &'a [i32],
}

/// VTK cell type id of a single-point cell.
const VTK_VERTEX: u8 = 1;

/// Writes a 2D point cloud with point data as an ASCII VTK XML
/// UnstructuredGrid (`.vtu`) file, atomically.
///
/// `points` are `(x, y)` coordinates (in the solver's length unit, normally
/// metres), written with `z = 0`. Each point gets one `VTK_VERTEX` cell.
/// `fields` are floating-point arrays (scalars or 2D vectors), `ints` are
/// `Int32` arrays.
///
/// # Errors
/// `InvalidInput` if a field has a number of components other than 1 or 2,
/// or a length that does not match the number of points; `InvalidData` if a
/// coordinate or value is NaN or infinite; otherwise any I/O error from
/// writing the file (the previous file, if any, is then left untouched).
pub fn write_vtu(path: &Path, points: &[[f64; 2]], fields: &[PointData], ints: &[IntData]) -> io::Result<()> {
    validate(points, fields, ints)?;
    // the body is built in memory and written with one call: through the
    // file's buffered writer, a `writeln!` a line was most of the time
    let mut body = Text::with_capacity(points.len() * (40 + 30 * fields.len()));
    write_vtu_body(&mut body, points, fields, ints)?;
    write_atomic_with(path, |w| w.write_all(&body.bytes))
}

/// Writes a ParaView Data collection (`.pvd`) listing time steps, atomically.
///
/// Each entry is `(time, file)`: the simulation time of the step (in the
/// solver's time unit, normally seconds) and the path of its `.vtu` file,
/// relative to the directory of the `.pvd` file. Opening the `.pvd` in
/// ParaView loads the files as one time series.
///
/// # Errors
/// `InvalidData` if a time is NaN or infinite; otherwise any I/O error from
/// writing the file.
pub fn write_pvd(path: &Path, entries: &[(f64, String)]) -> io::Result<()> {
    if let Some((t, file)) = entries.iter().find(|(t, _)| !t.is_finite()) {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!("pvd entry {file:?} has a non-finite time {t}"),
        ));
    }
    write_atomic_with(path, |w| {
        writeln!(w, "<?xml version=\"1.0\"?>")?;
        writeln!(
            w,
            "<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">"
        )?;
        writeln!(w, "  <Collection>")?;
        for (t, file) in entries {
            writeln!(
                w,
                "    <DataSet timestep=\"{}\" group=\"\" part=\"0\" file=\"{}\"/>",
                Real(*t),
                XmlEscaped(file)
            )?;
        }
        writeln!(w, "  </Collection>")?;
        writeln!(w, "</VTKFile>")
    })
}

/// Checks component counts, lengths and finiteness before anything is
/// written, so that a bad call never produces a file.
fn validate(points: &[[f64; 2]], fields: &[PointData], ints: &[IntData]) -> io::Result<()> {
    let n = points.len();
    if let Some(i) = points.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!("point {i} has a non-finite coordinate {:?}", points[i]),
        ));
    }
    for f in fields {
        if f.components != 1 && f.components != 2 {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("field {:?}: {} components, expected 1 or 2", f.name, f.components),
            ));
        }
        if f.values.len() != f.components * n {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!(
                    "field {:?}: {} values, expected {} ({} components x {} points)",
                    f.name,
                    f.values.len(),
                    f.components * n,
                    f.components,
                    n
                ),
            ));
        }
        if let Some(i) = f.values.iter().position(|v| !v.is_finite()) {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                format!(
                    "field {:?}: non-finite value {} at point {}",
                    f.name,
                    f.values[i],
                    i / f.components
                ),
            ));
        }
    }
    for f in ints {
        if f.values.len() != n {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!(
                    "integer field {:?}: {} values, expected {} (one per point)",
                    f.name,
                    f.values.len(),
                    n
                ),
            ));
        }
    }
    Ok(())
}

fn write_vtu_body(w: &mut Text, points: &[[f64; 2]], fields: &[PointData], ints: &[IntData]) -> io::Result<()> {
    let n = points.len();
    writeln!(w, "<?xml version=\"1.0\"?>")?;
    writeln!(
        w,
        "<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">"
    )?;
    writeln!(w, "  <UnstructuredGrid>")?;
    writeln!(w, "    <Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">")?;

    // Point data comes first in a Piece (VTK's element order).
    writeln!(w, "      <PointData>")?;
    for f in fields {
        let padded = if f.components == 2 { 3 } else { 1 };
        writeln!(
            w,
            "        <DataArray type=\"Float64\" Name=\"{}\" NumberOfComponents=\"{}\" format=\"ascii\">",
            XmlEscaped(f.name),
            padded
        )?;
        for tuple in f.values.chunks_exact(f.components) {
            match tuple {
                [v] => w.reals(&[*v], false),
                [x, y] => w.reals(&[*x, *y], true),
                _ => unreachable!("components validated to be 1 or 2"),
            }
        }
        writeln!(w, "        </DataArray>")?;
    }
    for f in ints {
        writeln!(
            w,
            "        <DataArray type=\"Int32\" Name=\"{}\" format=\"ascii\">",
            XmlEscaped(f.name)
        )?;
        write_wrapped(w, f.values.iter().map(|&v| i64::from(v)));
        writeln!(w, "        </DataArray>")?;
    }
    writeln!(w, "      </PointData>")?;

    writeln!(w, "      <Points>")?;
    writeln!(
        w,
        "        <DataArray type=\"Float64\" Name=\"Points\" NumberOfComponents=\"3\" format=\"ascii\">"
    )?;
    for p in points {
        w.reals(p, true);
    }
    writeln!(w, "        </DataArray>")?;
    writeln!(w, "      </Points>")?;

    // One VTK_VERTEX per point: connectivity i, offsets i + 1, types 1.
    writeln!(w, "      <Cells>")?;
    writeln!(
        w,
        "        <DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">"
    )?;
    write_wrapped(w, (0..n).map(|i| i as i64));
    writeln!(w, "        </DataArray>")?;
    writeln!(
        w,
        "        <DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">"
    )?;
    write_wrapped(w, (1..=n).map(|i| i as i64));
    writeln!(w, "        </DataArray>")?;
    writeln!(w, "        <DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">")?;
    write_wrapped(w, std::iter::repeat_n(i64::from(VTK_VERTEX), n));
    writeln!(w, "        </DataArray>")?;
    writeln!(w, "      </Cells>")?;

    writeln!(w, "    </Piece>")?;
    writeln!(w, "  </UnstructuredGrid>")?;
    writeln!(w, "</VTKFile>")
}

/// Writes integers 16 per line, indented, so large arrays stay readable.
fn write_wrapped(w: &mut Text, values: impl Iterator<Item = i64>) {
    const PER_LINE: usize = 16;
    let mut in_line = 0usize;
    let mut digits = itoa::Buffer::new();
    for v in values {
        if in_line == PER_LINE {
            w.bytes.push(b'\n');
            in_line = 0;
        }
        w.bytes
            .extend_from_slice(if in_line == 0 { INDENT.as_bytes() } else { b" " });
        w.bytes.extend_from_slice(digits.format(v).as_bytes());
        in_line += 1;
    }
    if in_line > 0 {
        w.bytes.push(b'\n');
    }
}

/// The indent of the data lines.
const INDENT: &str = "          ";

/// A file's text in memory: `write!` for the XML lines, [`Text::reals`]
/// for the data lines (no formatting machinery a value).
struct Text {
    bytes: Vec<u8>,
    real: ryu::Buffer,
}

impl Text {
    fn with_capacity(n: usize) -> Self {
        Self {
            bytes: Vec::with_capacity(n),
            real: ryu::Buffer::new(),
        }
    }

    /// One data line: the values as [`Real`] writes them, space-separated,
    /// and a zero `z` when `pad`.
    fn reals(&mut self, values: &[f64], pad: bool) {
        self.bytes.extend_from_slice(INDENT.as_bytes());
        for (k, &v) in values.iter().enumerate() {
            if k > 0 {
                self.bytes.push(b' ');
            }
            self.bytes
                .extend_from_slice(self.real.format_finite(flush_subnormal(v)).as_bytes());
        }
        self.bytes.extend_from_slice(if pad { b" 0\n" } else { b"\n" });
    }
}

impl Write for Text {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.bytes.extend_from_slice(buf);
        Ok(buf.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

/// A subnormal as the zero of its sign (see the module docs).
fn flush_subnormal(v: f64) -> f64 {
    if v.is_subnormal() {
        0.0f64.copysign(v)
    } else {
        v
    }
}

/// Displays a finite `f64` as its shortest round-trip text (ryu: `0.0015`,
/// `1.5e-7`), flushing subnormals to a signed zero (see the module docs).
struct Real(f64);

impl std::fmt::Display for Real {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(ryu::Buffer::new().format_finite(flush_subnormal(self.0)))
    }
}

/// Displays a string with the five XML special characters escaped, for use
/// inside a double-quoted attribute.
struct XmlEscaped<'a>(&'a str);

impl std::fmt::Display for XmlEscaped<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for c in self.0.chars() {
            match c {
                '&' => f.write_str("&amp;")?,
                '<' => f.write_str("&lt;")?,
                '>' => f.write_str("&gt;")?,
                '"' => f.write_str("&quot;")?,
                '\'' => f.write_str("&apos;")?,
                c => write!(f, "{c}")?,
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs;
    use std::path::PathBuf;

    /// A fresh, empty directory unique to this test and process.
    fn scratch_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("bempd-vtu-{}-{}", name, std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).expect("create scratch dir");
        dir
    }

    /// The value of attribute `name` in the start tag `tag` (text between
    /// `<` and `>`), unescaped.
    fn attr(tag: &str, name: &str) -> Option<String> {
        let key = format!(" {name}=\"");
        let start = tag.find(&key)? + key.len();
        let end = start + tag[start..].find('"')?;
        Some(
            tag[start..end]
                .replace("&lt;", "<")
                .replace("&gt;", ">")
                .replace("&quot;", "\"")
                .replace("&apos;", "'")
                .replace("&amp;", "&"),
        )
    }

    /// All start tags `<element ...>` / `<element .../>` in `xml`.
    fn tags<'a>(xml: &'a str, element: &str) -> Vec<&'a str> {
        let open = format!("<{element} ");
        let mut out = Vec::new();
        let mut rest = xml;
        while let Some(i) = rest.find(&open) {
            let tail = &rest[i..];
            let end = tail.find('>').expect("unterminated tag");
            out.push(&tail[..=end]);
            rest = &tail[end..];
        }
        out
    }

    /// A parsed `<DataArray>`: its attributes and whitespace-separated text.
    struct Array {
        name: Option<String>,
        kind: String,
        components: usize,
        tokens: Vec<String>,
    }

    /// Extracts every `<DataArray ...>...</DataArray>` in document order.
    fn data_arrays(xml: &str) -> Vec<Array> {
        let mut out = Vec::new();
        let mut rest = xml;
        while let Some(i) = rest.find("<DataArray ") {
            let tail = &rest[i..];
            let tag_end = tail.find('>').expect("unterminated DataArray tag");
            let tag = &tail[..=tag_end];
            let body_end = tail.find("</DataArray>").expect("unclosed DataArray");
            let body = &tail[tag_end + 1..body_end];
            out.push(Array {
                name: attr(tag, "Name"),
                kind: attr(tag, "type").expect("DataArray without type"),
                components: attr(tag, "NumberOfComponents")
                    .map(|s| s.parse().expect("NumberOfComponents"))
                    .unwrap_or(1),
                tokens: body.split_whitespace().map(str::to_owned).collect(),
            });
            assert_eq!(attr(tag, "format").as_deref(), Some("ascii"));
            rest = &tail[body_end..];
        }
        out
    }

    fn find<'a>(arrays: &'a [Array], name: &str) -> &'a Array {
        arrays
            .iter()
            .find(|a| a.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("no DataArray named {name:?}"))
    }

    fn floats(a: &Array) -> Vec<f64> {
        a.tokens.iter().map(|t| t.parse().expect("float token")).collect()
    }

    fn ints_of(a: &Array) -> Vec<i64> {
        a.tokens.iter().map(|t| t.parse().expect("int token")).collect()
    }

    /// Values that stress round-tripping: many digits, extreme exponents,
    /// negative zero.
    fn awkward_points() -> Vec<[f64; 2]> {
        vec![
            [0.1, 0.2],
            [std::f64::consts::PI, -std::f64::consts::E],
            [1.0e-300, f64::MIN],
            [f64::MIN_POSITIVE, 123_456_789.123_456_79],
            [-0.0, 1.0 / 3.0],
        ]
    }

    #[test]
    fn vtu_round_trips_points_and_fields_exactly() {
        let dir = scratch_dir("roundtrip");
        let path = dir.join("step_0001.vtu");
        let points = awkward_points();
        let n = points.len();
        let damage: Vec<f64> = (0..n).map(|i| i as f64 / 7.0).collect();
        let velocity: Vec<f64> = (0..2 * n).map(|i| (i as f64).sqrt() * -1.1e-7).collect();
        let flags: Vec<i32> = vec![0, -1, i32::MAX, i32::MIN, 42];
        write_vtu(
            &path,
            &points,
            &[
                PointData {
                    name: "damage",
                    components: 1,
                    values: &damage,
                },
                PointData {
                    name: "velocity",
                    components: 2,
                    values: &velocity,
                },
            ],
            &[IntData {
                name: "flag",
                values: &flags,
            }],
        )
        .expect("write_vtu");

        let xml = fs::read_to_string(&path).expect("read back");
        assert!(xml.starts_with("<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\""));
        assert!(xml.trim_end().ends_with("</VTKFile>"));
        let arrays = data_arrays(&xml);

        let pts = find(&arrays, "Points");
        assert_eq!(pts.components, 3);
        let coords = floats(pts);
        assert_eq!(coords.len(), 3 * n);
        for (i, p) in points.iter().enumerate() {
            assert_eq!(coords[3 * i].to_bits(), p[0].to_bits(), "x of point {i}");
            assert_eq!(coords[3 * i + 1].to_bits(), p[1].to_bits(), "y of point {i}");
            assert_eq!(coords[3 * i + 2], 0.0, "z of point {i}");
        }

        let d = find(&arrays, "damage");
        assert_eq!((d.kind.as_str(), d.components), ("Float64", 1));
        let d_read = floats(d);
        assert_eq!(d_read.len(), n);
        for (a, b) in d_read.iter().zip(&damage) {
            assert_eq!(a.to_bits(), b.to_bits());
        }

        let flag = find(&arrays, "flag");
        assert_eq!(flag.kind, "Int32");
        assert_eq!(ints_of(flag), flags.iter().map(|&v| i64::from(v)).collect::<Vec<_>>());
        fs::remove_dir_all(&dir).expect("cleanup");
    }

    #[test]
    fn vtu_pads_2d_vectors_to_3_components() {
        let dir = scratch_dir("padding");
        let path = dir.join("v.vtu");
        let points = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
        let u = [1.5, -2.5, 3.25e-9, 4.0, -0.0, 6.0];
        write_vtu(
            &path,
            &points,
            &[PointData {
                name: "displacement",
                components: 2,
                values: &u,
            }],
            &[],
        )
        .expect("write_vtu");
        let xml = fs::read_to_string(&path).expect("read back");
        let arrays = data_arrays(&xml);
        let disp = find(&arrays, "displacement");
        assert_eq!(disp.components, 3);
        let vals = floats(disp);
        assert_eq!(vals.len(), 9);
        for i in 0..3 {
            assert_eq!(vals[3 * i].to_bits(), u[2 * i].to_bits());
            assert_eq!(vals[3 * i + 1].to_bits(), u[2 * i + 1].to_bits());
            assert_eq!(vals[3 * i + 2], 0.0);
        }
        fs::remove_dir_all(&dir).expect("cleanup");
    }

    #[test]
    fn vtu_has_matching_counts_and_vertex_cells() {
        let dir = scratch_dir("counts");
        let path = dir.join("cells.vtu");
        let n = 37; // more than one line of wrapped integers
        let points: Vec<[f64; 2]> = (0..n).map(|i| [i as f64, -(i as f64)]).collect();
        write_vtu(&path, &points, &[], &[]).expect("write_vtu");
        let xml = fs::read_to_string(&path).expect("read back");

        let pieces = tags(&xml, "Piece");
        assert_eq!(pieces.len(), 1);
        assert_eq!(attr(pieces[0], "NumberOfPoints"), Some(n.to_string()));
        assert_eq!(attr(pieces[0], "NumberOfCells"), Some(n.to_string()));

        let arrays = data_arrays(&xml);
        let conn = find(&arrays, "connectivity");
        let offsets = find(&arrays, "offsets");
        let types = find(&arrays, "types");
        assert_eq!(ints_of(conn), (0..n as i64).collect::<Vec<_>>());
        assert_eq!(ints_of(offsets), (1..=n as i64).collect::<Vec<_>>());
        assert_eq!(types.kind, "UInt8");
        assert_eq!(ints_of(types), vec![1; n]);
        assert_eq!(floats(find(&arrays, "Points")).len(), 3 * n);
        fs::remove_dir_all(&dir).expect("cleanup");
    }

    #[test]
    fn vtu_with_no_points_is_valid() {
        let dir = scratch_dir("empty");
        let path = dir.join("empty.vtu");
        write_vtu(
            &path,
            &[],
            &[PointData {
                name: "s",
                components: 1,
                values: &[],
            }],
            &[IntData { name: "i", values: &[] }],
        )
        .expect("write_vtu");
        let xml = fs::read_to_string(&path).expect("read back");
        let pieces = tags(&xml, "Piece");
        assert_eq!(attr(pieces[0], "NumberOfPoints").as_deref(), Some("0"));
        let arrays = data_arrays(&xml);
        assert!(arrays.iter().all(|a| a.tokens.is_empty()));
        fs::remove_dir_all(&dir).expect("cleanup");
    }

    #[test]
    fn vtu_escapes_array_names() {
        let dir = scratch_dir("escape");
        let path = dir.join("names.vtu");
        let name = "sigma<xx> & \"von Mises\"";
        write_vtu(
            &path,
            &[[0.0, 0.0]],
            &[PointData {
                name,
                components: 1,
                values: &[1.0],
            }],
            &[],
        )
        .expect("write_vtu");
        let xml = fs::read_to_string(&path).expect("read back");
        assert!(!xml.contains(name));
        let arrays = data_arrays(&xml);
        assert_eq!(floats(find(&arrays, name)), vec![1.0]);
        fs::remove_dir_all(&dir).expect("cleanup");
    }

    #[test]
    fn vtu_flushes_subnormals_to_zero() {
        let dir = scratch_dir("subnormal");
        let path = dir.join("s.vtu");
        let tiny = f64::MIN_POSITIVE / 8.0;
        assert!(tiny.is_subnormal());
        write_vtu(
            &path,
            &[[tiny, -tiny]],
            &[PointData {
                name: "s",
                components: 1,
                values: &[-tiny],
            }],
            &[],
        )
        .expect("write_vtu");
        let xml = fs::read_to_string(&path).expect("read back");
        let arrays = data_arrays(&xml);
        let p = floats(find(&arrays, "Points"));
        assert_eq!(p[0].to_bits(), 0.0f64.to_bits());
        assert_eq!(p[1].to_bits(), (-0.0f64).to_bits());
        assert_eq!(floats(find(&arrays, "s"))[0].to_bits(), (-0.0f64).to_bits());
        fs::remove_dir_all(&dir).expect("cleanup");
    }

    #[test]
    fn vtu_rejects_length_mismatch() {
        let dir = scratch_dir("mismatch");
        let path = dir.join("bad.vtu");
        let points = [[0.0, 0.0], [1.0, 1.0]];
        let err = write_vtu(
            &path,
            &points,
            &[PointData {
                name: "u",
                components: 2,
                values: &[1.0, 2.0, 3.0],
            }],
            &[],
        )
        .expect_err("vector length mismatch");
        assert_eq!(err.kind(), io::ErrorKind::InvalidInput);
        assert!(err.to_string().contains("\"u\""), "{err}");

        let err = write_vtu(
            &path,
            &points,
            &[],
            &[IntData {
                name: "id",
                values: &[1],
            }],
        )
        .expect_err("int length mismatch");
        assert_eq!(err.kind(), io::ErrorKind::InvalidInput);

        let err = write_vtu(
            &path,
            &points,
            &[PointData {
                name: "t",
                components: 3,
                values: &[0.0; 6],
            }],
            &[],
        )
        .expect_err("3 components are not accepted");
        assert_eq!(err.kind(), io::ErrorKind::InvalidInput);

        assert!(!path.exists(), "no file may be written on invalid input");
        assert_eq!(fs::read_dir(&dir).expect("read_dir").count(), 0);
        fs::remove_dir_all(&dir).expect("cleanup");
    }

    #[test]
    fn vtu_rejects_non_finite_values() {
        let dir = scratch_dir("nonfinite");
        let path = dir.join("nan.vtu");
        let err = write_vtu(
            &path,
            &[[0.0, 0.0]],
            &[PointData {
                name: "p",
                components: 1,
                values: &[f64::NAN],
            }],
            &[],
        )
        .expect_err("NaN value");
        assert_eq!(err.kind(), io::ErrorKind::InvalidData);
        let err = write_vtu(&path, &[[f64::INFINITY, 0.0]], &[], &[]).expect_err("inf point");
        assert_eq!(err.kind(), io::ErrorKind::InvalidData);
        assert!(!path.exists());
        fs::remove_dir_all(&dir).expect("cleanup");
    }

    #[test]
    fn pvd_lists_time_steps_in_order() {
        let dir = scratch_dir("pvd");
        let path = dir.join("run.pvd");
        let entries = vec![
            (0.0, "vtu/step_0000.vtu".to_string()),
            (1.25e-6, "vtu/step_0001.vtu".to_string()),
            (0.1 + 0.2, "vtu/a&b.vtu".to_string()),
        ];
        write_pvd(&path, &entries).expect("write_pvd");
        let xml = fs::read_to_string(&path).expect("read back");
        let root = tags(&xml, "VTKFile");
        assert_eq!(attr(root[0], "type").as_deref(), Some("Collection"));
        assert!(xml.contains("<Collection>") && xml.contains("</Collection>"));
        let sets = tags(&xml, "DataSet");
        assert_eq!(sets.len(), entries.len());
        for (tag, (t, file)) in sets.iter().zip(&entries) {
            assert!(tag.ends_with("/>"), "{tag}");
            let ts: f64 = attr(tag, "timestep").expect("timestep").parse().expect("number");
            assert_eq!(ts.to_bits(), t.to_bits());
            assert_eq!(attr(tag, "file").as_deref(), Some(file.as_str()));
            assert_eq!(attr(tag, "part").as_deref(), Some("0"));
        }
        assert!(xml.contains("a&amp;b.vtu"));

        let err = write_pvd(&path, &[(f64::NAN, "x.vtu".into())]).expect_err("NaN time");
        assert_eq!(err.kind(), io::ErrorKind::InvalidData);
        // The earlier, valid file is still there.
        let kept = fs::read_to_string(&path).expect("read");
        assert_eq!(tags(&kept, "DataSet").len(), 3);
        fs::remove_dir_all(&dir).expect("cleanup");
    }
}
