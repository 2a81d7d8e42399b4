//! Line plots to PNG (energy histories, crack-tip positions, convergence
//! curves, ...) with the plotters bitmap backend.
//!
//! Text is rendered through plotters' `ab_glyph` path with the bundled
//! DejaVu Sans font (`assets/DejaVuSans.ttf`, embedded with
//! `include_bytes!`), so no system font libraries (fontconfig, freetype) are
//! needed at build or run time. The font is registered once per process
//! under the family name [`FONT_FAMILY`] (`"sans-serif"`, the family plotters
//! uses for its default styles).
//!
//! Plots get automatic axis ranges with a 5 % margin, a fixed palette of
//! eight colours (cycling for more series), a legend when any series has a
//! label, and axis labels. Non-finite samples (NaN, ±inf in `x` or `y`) are
//! skipped: the line is broken at them rather than bridged. PNG files are
//! written atomically (rendered in memory, written to a temporary sibling,
//! renamed).

use std::io;
use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::element::{Drawable, PointCollection};
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle, RGBColor};
use plotters_backend::{BackendCoord, DrawingErrorKind};

use super::atomic::write_atomic_with;

/// Font family name under which the bundled DejaVu Sans is registered.
pub const FONT_FAMILY: &str = "sans-serif";

/// DejaVu Sans (see `assets/DejaVu-LICENSE.txt`).
static FONT_BYTES: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// Outcome of the one-time font registration.
static FONT_REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();

/// Series colours: a qualitative palette, readable on white.
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),  // blue
    RGBColor(255, 127, 14),  // orange
    RGBColor(44, 160, 44),   // green
    RGBColor(214, 39, 40),   // red
    RGBColor(148, 103, 189), // purple
    RGBColor(140, 86, 75),   // brown
    RGBColor(227, 119, 194), // pink
    RGBColor(23, 190, 207),  // cyan
];

/// Smallest accepted image width, in pixels.
pub const MIN_WIDTH: u32 = 120;
/// Smallest accepted height of one panel, in pixels.
pub const MIN_PANEL_HEIGHT: u32 = 90;
/// Largest accepted width or height, in pixels.
pub const MAX_DIMENSION: u32 = 16384;

/// One curve: `y[i]` against `x[i]`.
#[derive(Debug, Clone)]
pub struct Series<'a> {
    /// Legend text; an empty label leaves the series out of the legend.
    pub label: String,
    /// Abscissae (any unit; the axis label should name it).
    pub x: &'a [f64],
    /// Ordinates, same length as `x`.
    pub y: &'a [f64],
}

/// A single chart: title, axis labels and the curves drawn on it.
#[derive(Debug, Clone)]
pub struct LinePlot<'a> {
    /// Caption above the chart; empty for none.
    pub title: String,
    /// Horizontal axis label, including the unit, e.g. `"t [s]"`.
    pub x_label: String,
    /// Vertical axis label, including the unit, e.g. `"E [J/m]"`.
    pub y_label: String,
    /// Curves; colours are assigned in order from a fixed palette.
    pub series: Vec<Series<'a>>,
}

/// Errors from [`plot_lines`] and [`plot_panels`].
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// Bad arguments (length mismatch, size out of range, no panels).
    #[error("invalid plot input: {0}")]
    InvalidInput(String),
    /// The bundled font could not be registered with plotters.
    #[error("font registration failed: {0}")]
    Font(String),
    /// plotters failed while drawing or encoding the image.
    #[error("drawing failed: {0}")]
    Drawing(String),
    /// File system error while writing or renaming the PNG.
    #[error("I/O error writing plot: {0}")]
    Io(#[from] io::Error),
}

/// Renders one line plot to a PNG file at `path`, atomically.
///
/// `size` is `(width, height)` in pixels; the file is PNG whatever the
/// extension of `path`.
///
/// # Errors
/// [`PlotError::InvalidInput`] if a series has `x.len() != y.len()` or the
/// size is outside `MIN_WIDTH..=MAX_DIMENSION` by
/// `MIN_PANEL_HEIGHT..=MAX_DIMENSION`; [`PlotError::Drawing`] /
/// [`PlotError::Io`] if rendering or writing fails (an existing file at
/// `path` is then left untouched).
pub fn plot_lines(path: &Path, plot: &LinePlot, size: (u32, u32)) -> Result<(), PlotError> {
    plot_panels(path, std::slice::from_ref(plot), size)
}

/// Renders several line plots stacked vertically (equal heights, first on
/// top) into one PNG file at `path`, atomically.
///
/// `size` is the `(width, height)` of the whole image in pixels.
///
/// # Errors
/// As [`plot_lines`]; additionally [`PlotError::InvalidInput`] if `panels`
/// is empty or a panel would be less than [`MIN_PANEL_HEIGHT`] pixels high.
pub fn plot_panels(path: &Path, panels: &[LinePlot], size: (u32, u32)) -> Result<(), PlotError> {
    validate(panels, size)?;
    ensure_font()?;
    render_atomic(path, size, |root| {
        let areas = root.split_evenly((panels.len(), 1));
        for (area, plot) in areas.iter().zip(panels) {
            draw_plot(area, plot)?;
        }
        Ok(())
    })
}

/// Checks sizes and series lengths before any file is touched.
fn validate(panels: &[LinePlot], (w, h): (u32, u32)) -> Result<(), PlotError> {
    if panels.is_empty() {
        return Err(PlotError::InvalidInput("no panels to plot".into()));
    }
    let rows = u32::try_from(panels.len()).unwrap_or(u32::MAX);
    if !(MIN_WIDTH..=MAX_DIMENSION).contains(&w) || h > MAX_DIMENSION || h / rows < MIN_PANEL_HEIGHT {
        return Err(PlotError::InvalidInput(format!(
            "image size {w}x{h} for {} panel(s): width must be {MIN_WIDTH}..={MAX_DIMENSION}, \
             height at most {MAX_DIMENSION} and at least {MIN_PANEL_HEIGHT} per panel",
            panels.len()
        )));
    }
    for plot in panels {
        for s in &plot.series {
            if s.x.len() != s.y.len() {
                return Err(PlotError::InvalidInput(format!(
                    "series {:?} in plot {:?}: {} x values but {} y values",
                    s.label,
                    plot.title,
                    s.x.len(),
                    s.y.len()
                )));
            }
        }
    }
    Ok(())
}

/// Registers the bundled font with plotters, once per process.
fn ensure_font() -> Result<(), PlotError> {
    FONT_REGISTERED
        .get_or_init(|| {
            // plotters' `InvalidFont` error carries no information (and
            // implements neither Debug nor Display), so describe it here.
            register_font(FONT_FAMILY, FontStyle::Normal, FONT_BYTES)
                .map_err(|_| "bundled DejaVuSans.ttf is not a valid font".to_string())
        })
        .clone()
        .map_err(PlotError::Font)
}

fn drawing_error(e: impl std::fmt::Display) -> PlotError {
    PlotError::Drawing(e.to_string())
}

/// Renders with `draw` into an RGB image in memory, white to start with,
/// and writes it to `path` as a PNG, atomically (`super::atomic`: an
/// existing file is left untouched on failure).
///
/// The PNG takes the Paeth filter on every row, with fast compression:
/// the two-subdomain cantilever's 1000 × 900 history plot takes 5.5 ms
/// and 121 KB, where the bitmap backend's own encoder (through `image`:
/// the best of the five filters per row) took 6.7 ms and 112 KB, and one
/// fixed Sub, Up or Average filter left 3–5 times the bytes (best of ten
/// renderings each).
fn render_atomic(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), PlotError>,
) -> Result<(), PlotError> {
    let (w, h) = size;
    let mut image = White::new(3 * w as usize * h as usize);
    let rgb = image.as_mut_slice();
    {
        let root = BitMapBackend::with_buffer(rgb, size).into_drawing_area();
        draw(&root)?;
        root.present().map_err(drawing_error)?;
    }
    write_atomic_with(path, |out| write_png(out, rgb, size))?;
    Ok(())
}

/// A white image buffer (every byte 255). One of 2 MiB or more is placed on
/// 2 MiB boundaries and, on Linux, marked for transparent huge pages: its
/// first touch then faults in a few 2 MiB pages instead of a 4 KiB page at
/// a time (the 1000 × 900 history plot's 2.7 MB: 0.45 against 3.0 ms of
/// CPU to allocate and fill, 660 page faults against 4, measured in
/// separate processes on the machine of PERFORMANCE.md).
struct White {
    ptr: std::ptr::NonNull<u8>,
    len: usize,
    layout: std::alloc::Layout,
}

impl White {
    const HUGE: usize = 2 << 20;

    fn new(len: usize) -> Self {
        let align = if len >= Self::HUGE { Self::HUGE } else { 64 };
        let layout = std::alloc::Layout::from_size_align(len.max(1).next_multiple_of(align), align)
            .expect("an image buffer's layout");
        // SAFETY: the layout's size is nonzero
        let raw = unsafe { std::alloc::alloc(layout) };
        let Some(ptr) = std::ptr::NonNull::new(raw) else {
            std::alloc::handle_alloc_error(layout)
        };
        #[cfg(target_os = "linux")]
        if align == Self::HUGE {
            // SAFETY: the range is the allocation just made; the advice
            // changes how pages are backed, not their contents (an error,
            // e.g. without huge-page support, leaves 4 KiB pages)
            unsafe { libc::madvise(ptr.as_ptr().cast(), layout.size(), libc::MADV_HUGEPAGE) };
        }
        // SAFETY: `len` bytes from ptr are allocated (layout.size() >= len)
        unsafe { ptr.as_ptr().write_bytes(255, len) };
        Self { ptr, len, layout }
    }

    fn as_mut_slice(&mut self) -> &mut [u8] {
        // SAFETY: `len` bytes from ptr are allocated and initialized
        unsafe { std::slice::from_raw_parts_mut(self.ptr.as_ptr(), self.len) }
    }
}

impl Drop for White {
    fn drop(&mut self) {
        // SAFETY: allocated in `new` with this layout
        unsafe { std::alloc::dealloc(self.ptr.as_ptr(), self.layout) };
    }
}

/// Encodes an 8-bit RGB image as PNG into `out`.
fn write_png(out: &mut dyn io::Write, rgb: &[u8], (w, h): (u32, u32)) -> io::Result<()> {
    let mut encoder = png::Encoder::new(out, w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::Fast);
    encoder.set_filter(png::Filter::Paeth);
    let mut writer = encoder.write_header().map_err(io::Error::other)?;
    writer.write_image_data(rgb).map_err(io::Error::other)?;
    writer.finish().map_err(io::Error::other)
}

/// Draws one chart (axes, grid, curves, legend) filling `area`.
fn draw_plot<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, plot: &LinePlot) -> Result<(), PlotError> {
    let (w, h) = area.dim_in_pixel();
    // Text and line sizes follow the panel size; 1.0 at about 700x450 px.
    let s = (f64::from(h) / 450.0).min(f64::from(w) / 700.0).clamp(0.5, 3.0);
    let px = |v: f64| (v * s).round().max(1.0) as u32;
    let font = |size: f64| (FONT_FAMILY, size * s);

    let finite = || {
        plot.series
            .iter()
            .flat_map(|sr| sr.x.iter().zip(sr.y).filter(|(x, y)| x.is_finite() && y.is_finite()))
    };
    let (x0, x1) = axis_range(finite().map(|(x, _)| *x));
    let (y0, y1) = axis_range(finite().map(|(_, y)| *y));

    let mut builder = ChartBuilder::on(area);
    builder
        .margin(px(12.0))
        .x_label_area_size(px(48.0))
        .y_label_area_size(px(82.0));
    if !plot.title.is_empty() {
        builder.caption(&plot.title, font(22.0));
    }
    let mut chart = builder.build_cartesian_2d(x0..x1, y0..y1).map_err(drawing_error)?;

    let x_fmt = tick_formatter(x0, x1);
    let y_fmt = tick_formatter(y0, y1);
    chart
        .configure_mesh()
        .x_desc(plot.x_label.as_str())
        .y_desc(plot.y_label.as_str())
        .label_style(font(14.0))
        .axis_desc_style(font(16.0))
        .x_labels(8)
        .y_labels(8)
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .bold_line_style(RGBColor(200, 200, 200))
        .light_line_style(RGBColor(238, 238, 238))
        .max_light_lines(4)
        .draw()
        .map_err(drawing_error)?;

    let mut any_label = false;
    for (k, series) in plot.series.iter().enumerate() {
        let style = PALETTE[k % PALETTE.len()].stroke_width(px(2.0));
        let legend_len = px(22.0) as i32;
        let mut labelled = series.label.is_empty();
        for mut segment in finite_runs(series.x, series.y) {
            // Only clipped (beyond ±RANGE_LIMIT) samples change here; it keeps
            // every pixel coordinate inside the plotting area.
            for p in &mut segment {
                *p = (p.0.clamp(x0, x1), p.1.clamp(y0, y1));
            }
            let anno = if let [p] = segment.as_slice() {
                // An isolated sample: a dot, since a one-point line is invisible.
                chart
                    .draw_series(std::iter::once(Circle::new(*p, px(3.0), style.filled())))
                    .map_err(drawing_error)?
            } else {
                chart
                    .draw_series(std::iter::once(ThickLine {
                        points: segment,
                        color: PALETTE[k % PALETTE.len()],
                        width: px(2.0),
                    }))
                    .map_err(drawing_error)?
            };
            if !labelled {
                anno.label(series.label.as_str())
                    .legend(move |(x, y)| PathElement::new([(x, y), (x + legend_len, y)], style));
                labelled = true;
            }
        }
        if !labelled {
            // No finite data at all: still list the series in the legend.
            chart
                .draw_series(LineSeries::new(std::iter::empty(), style))
                .map_err(drawing_error)?
                .label(series.label.as_str())
                .legend(move |(x, y)| PathElement::new([(x, y), (x + legend_len, y)], style));
        }
        any_label |= !series.label.is_empty();
    }

    if any_label {
        chart
            .configure_series_labels()
            .label_font(font(14.0))
            .margin(px(8.0))
            .legend_area_size(px(30.0))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .position(legend_corner(finite().map(|(x, y)| (*x, *y)), (x0, x1), (y0, y1)))
            .draw()
            .map_err(drawing_error)?;
    }
    Ok(())
}

/// A polyline `width` pixels thick, drawn segment by segment as runs of
/// pixels: a steep segment (|dy| ≥ |dx|) as one vertical run per column it
/// crosses, `width` pixels wide; a flatter one as one horizontal run per
/// row, `width` pixels high. Each run is one filled rectangle. plotters
/// draws a line thicker than one pixel as one polygon around the whole
/// path and fills it, and its one-pixel lines pixel by pixel with
/// anti-aliasing: on the two-subdomain cantilever's history plot (four
/// series of 2001 samples, under half a pixel apart) the polygon took 17M
/// of the run's 528M instructions, two one-pixel lines side by side 14M
/// (callgrind).
struct ThickLine {
    points: Vec<(f64, f64)>,
    color: RGBColor,
    width: u32,
}

impl<'a> PointCollection<'a, (f64, f64)> for &'a ThickLine {
    type Point = &'a (f64, f64);
    type IntoIter = &'a [(f64, f64)];
    fn point_iter(self) -> &'a [(f64, f64)] {
        &self.points
    }
}

impl<DB: DrawingBackend> Drawable<DB> for ThickLine {
    fn draw<I: Iterator<Item = BackendCoord>>(
        &self,
        points: I,
        backend: &mut DB,
        _: (u32, u32),
    ) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
        let style = self.color.filled();
        let w = i32::try_from(self.width.max(1)).unwrap_or(1);
        // the runs' thickness lo..lo + w about the line: 0, 1 for two pixels
        let lo = -(w - 1) / 2;
        let mut from: Option<BackendCoord> = None;
        for to in points {
            if let Some(a) = from {
                let steep = (to.0 - a.0).abs() <= (to.1 - a.1).abs();
                // as (along, across): runs along `across`, one per `along`
                let (p, q) = if steep {
                    ((a.0, a.1), (to.0, to.1))
                } else {
                    ((a.1, a.0), (to.1, to.0))
                };
                let (p, q) = if p.0 <= q.0 { (p, q) } else { (q, p) };
                for (k, first, last) in runs(p, q) {
                    let (lo_k, hi_k) = (p.0 + k + lo, p.0 + k + lo + w);
                    // a filled rectangle's corner past the last pixel (the
                    // bitmap backend fills up to it, exclusive)
                    let (ul, br) = if steep {
                        ((lo_k, first), (hi_k, last + 1))
                    } else {
                        ((first, lo_k), (last + 1, hi_k))
                    };
                    backend.draw_rect(ul, br, &style, true)?;
                }
            }
            from = Some(to);
        }
        Ok(())
    }
}

/// The runs of a segment from `p` to `q` (`p.0 ≤ q.0`, steep: |Δ1| ≥ |Δ0|)
/// in its own coordinates (along, across): for each step k = 0..=Δ0 along,
/// the first and last pixel across, those of the line over [k − ½, k + ½]
/// (clamped to the segment); neighbouring runs share their end pixel, so
/// the line has no gap.
fn runs((a0, a1): (i32, i32), (b0, b1): (i32, i32)) -> impl Iterator<Item = (i32, i32, i32)> {
    let n = b0 - a0;
    // the pixel across at t steps along (n > 0)
    let at = move |t: f64| a1 + (f64::from(b1 - a1) * t / f64::from(n)).round() as i32;
    (0..=n).map(move |k| {
        let (s, e) = if n == 0 {
            (a1, b1)
        } else {
            (
                at((f64::from(k) - 0.5).max(0.0)),
                at((f64::from(k) + 0.5).min(f64::from(n))),
            )
        };
        (k, s.min(e), s.max(e))
    })
}

/// Picks the legend corner covering the fewest samples: upper right, upper
/// left, lower right, lower left, in that order of preference on ties.
fn legend_corner(
    points: impl Iterator<Item = (f64, f64)>,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> SeriesLabelPosition {
    // Rough legend footprint as a fraction of the plotting area.
    const W: f64 = 0.4;
    const H: f64 = 0.35;
    let mut counts = [0usize; 4]; // UR, UL, LR, LL
    for (x, y) in points {
        let u = (x - x0) / (x1 - x0);
        let v = (y - y0) / (y1 - y0);
        let (right, left, top, bottom) = (u >= 1.0 - W, u <= W, v >= 1.0 - H, v <= H);
        counts[0] += usize::from(right && top);
        counts[1] += usize::from(left && top);
        counts[2] += usize::from(right && bottom);
        counts[3] += usize::from(left && bottom);
    }
    let best = (0..4).min_by_key(|&i| (counts[i], i)).unwrap_or(0);
    match best {
        1 => SeriesLabelPosition::UpperLeft,
        2 => SeriesLabelPosition::LowerRight,
        3 => SeriesLabelPosition::LowerLeft,
        _ => SeriesLabelPosition::UpperRight,
    }
}

/// Splits `(x[i], y[i])` into maximal runs of consecutive finite samples.
fn finite_runs(x: &[f64], y: &[f64]) -> Vec<Vec<(f64, f64)>> {
    let mut runs = Vec::new();
    let mut current = Vec::new();
    for (&xi, &yi) in x.iter().zip(y) {
        if xi.is_finite() && yi.is_finite() {
            current.push((xi, yi));
        } else if !current.is_empty() {
            runs.push(std::mem::take(&mut current));
        }
    }
    if !current.is_empty() {
        runs.push(current);
    }
    runs
}

/// Largest magnitude an axis range may reach (so `hi - lo` stays finite).
const RANGE_LIMIT: f64 = f64::MAX / 4.0;

/// Axis range covering `values` (all finite) with a 5 % margin each side.
///
/// No values gives `0..1`; equal (or numerically equal) values `c` give
/// `c ± 10 %` (`-1..1` for zero). Magnitudes are clipped to
/// [`RANGE_LIMIT`].
fn axis_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if lo > hi {
        return (0.0, 1.0);
    }
    // plotters' tick search never terminates if `hi - lo` overflows to
    // infinity, so absurdly large values are clipped to ±f64::MAX / 4.
    let (lo, hi) = (lo.clamp(-RANGE_LIMIT, RANGE_LIMIT), hi.clamp(-RANGE_LIMIT, RANGE_LIMIT));
    let scale = lo.abs().max(hi.abs());
    let span = hi - lo;
    if span <= scale * 1e-12 {
        let c = 0.5 * lo + 0.5 * hi;
        let half = if c == 0.0 { 1.0 } else { 0.1 * c.abs() };
        return (c - half, c + half);
    }
    let margin = 0.05 * span;
    (lo - margin, hi + margin)
}

/// Tick label formatter for an axis spanning `lo..hi`: plain decimals for
/// moderate magnitudes, scientific notation for very large or small ones,
/// with just enough digits to tell neighbouring ticks apart.
fn tick_formatter(lo: f64, hi: f64) -> impl Fn(&f64) -> String {
    let magnitude = lo.abs().max(hi.abs());
    let step = (0.5 * hi - 0.5 * lo) / 5.0; // about a tenth of the span
    let scientific = !(1e-3..1e5).contains(&magnitude);
    let digits = if scientific {
        // Mantissa digits after the point.
        ((magnitude / step).log10().ceil() + 1.0).clamp(1.0, 15.0) as usize
    } else {
        // Decimal places.
        ((-step.log10()).ceil() + 1.0).clamp(0.0, 15.0) as usize
    };
    move |v: &f64| {
        let v = *v;
        // Ticks that should be zero often come out as ±1e-17.
        if v.abs() <= step * 1e-6 {
            return "0".to_string();
        }
        if scientific {
            let text = format!("{v:.digits$e}");
            match text.split_once('e') {
                Some((mantissa, exp)) => format!("{}e{exp}", trim_zeros(mantissa)),
                None => text,
            }
        } else {
            trim_zeros(&format!("{v:.digits$}")).to_string()
        }
    }
}

/// Removes trailing zeros after a decimal point, and then the point itself.
fn trim_zeros(s: &str) -> &str {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        s
    }
}

/// Renders a damage map: each node a square cell of side `spacing` (m),
/// coloured from white (φ = 0) through yellow to dark red (φ ≥ 0.5, the
/// crack), with the title above. `width` in pixels; the height follows the
/// aspect ratio of the nodes' bounding box.
pub fn plot_damage(
    path: &Path,
    title: &str,
    points: &[[f64; 2]],
    damage: &[f64],
    spacing: f64,
    width: u32,
) -> Result<(), PlotError> {
    if points.len() != damage.len() || points.is_empty() {
        return Err(PlotError::InvalidInput(format!(
            "damage map: {} points, {} damage values",
            points.len(),
            damage.len()
        )));
    }
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in points {
        lo = [lo[0].min(p[0]), lo[1].min(p[1])];
        hi = [hi[0].max(p[0]), hi[1].max(p[1])];
    }
    let h = 0.5 * spacing;
    let (x0, x1, y0, y1) = (lo[0] - h, hi[0] + h, lo[1] - h, hi[1] + h);
    let width = width.clamp(MIN_WIDTH, MAX_DIMENSION);
    let plot_h = ((width as f64 - 120.0) * (y1 - y0) / (x1 - x0)).max(60.0) as u32;
    let height = (plot_h + 110).min(MAX_DIMENSION);
    ensure_font()?;
    render_atomic(path, (width, height), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT_FAMILY, 20.0))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(drawing_error)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("x [m]")
            .y_desc("y [m]")
            .label_style((FONT_FAMILY, 12.0))
            .draw()
            .map_err(drawing_error)?;
        let colour = |d: f64| {
            // white → yellow (φ = 0.25) → dark red (φ ≥ 0.5)
            let t = (d / 0.5).clamp(0.0, 1.0);
            if t < 0.5 {
                let s = t / 0.5;
                RGBColor(255, 255, (255.0 * (1.0 - s)) as u8)
            } else {
                let s = (t - 0.5) / 0.5;
                RGBColor((255.0 - 115.0 * s) as u8, (255.0 * (1.0 - s)) as u8, 0)
            }
        };
        chart
            .draw_series(
                points
                    .iter()
                    .zip(damage)
                    .filter(|(_, &d)| d > 0.0)
                    .map(|(p, &d)| Rectangle::new([(p[0] - h, p[1] - h), (p[0] + h, p[1] + h)], colour(d).filled())),
            )
            .map_err(drawing_error)?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs;
    use std::path::PathBuf;

    /// A fresh, empty directory unique to this test and process.
    fn scratch_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("bempd-plot-{}-{}", name, std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).expect("create scratch dir");
        dir
    }

    const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];

    /// Checks the PNG signature and returns the IHDR `(width, height)`.
    fn png_size(path: &Path) -> (u32, u32) {
        let bytes = fs::read(path).expect("read png");
        assert!(bytes.len() > 33, "file too short for a PNG");
        assert_eq!(bytes[..8], PNG_SIGNATURE, "PNG signature");
        // First chunk: 4-byte length (13), "IHDR", then width and height.
        assert_eq!(&bytes[8..16], b"\0\0\0\x0dIHDR");
        let be = |i: usize| u32::from_be_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
        (be(16), be(20))
    }

    fn only_file(dir: &Path) -> String {
        let names: Vec<String> = fs::read_dir(dir)
            .expect("read_dir")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names.len(), 1, "expected exactly one file, got {names:?}");
        names[0].clone()
    }

    fn sine_plot<'a>(x: &'a [f64], y1: &'a [f64], y2: &'a [f64]) -> LinePlot<'a> {
        LinePlot {
            title: "Energy balance".into(),
            x_label: "t [s]".into(),
            y_label: "E [J/m]".into(),
            series: vec![
                Series {
                    label: "kinetic".into(),
                    x,
                    y: y1,
                },
                Series {
                    label: "strain".into(),
                    x,
                    y: y2,
                },
            ],
        }
    }

    #[test]
    fn plot_lines_writes_png_of_requested_size() {
        let dir = scratch_dir("size");
        let path = dir.join("energy.png");
        let x: Vec<f64> = (0..200).map(|i| i as f64 * 1e-6).collect();
        let y1: Vec<f64> = x.iter().map(|t| (t * 3e4).sin().powi(2)).collect();
        let y2: Vec<f64> = y1.iter().map(|v| 1.0 - v).collect();
        plot_lines(&path, &sine_plot(&x, &y1, &y2), (640, 420)).expect("plot");
        assert_eq!(png_size(&path), (640, 420));
        assert_eq!(only_file(&dir), "energy.png");
        // Overwriting an existing plot works and leaves no temp files.
        plot_lines(&path, &sine_plot(&x, &y2, &y1), (300, 200)).expect("replot");
        assert_eq!(png_size(&path), (300, 200));
        assert_eq!(only_file(&dir), "energy.png");
        fs::remove_dir_all(&dir).expect("cleanup");
    }

    #[test]
    fn plot_panels_stacks_into_one_png() {
        let dir = scratch_dir("panels");
        let path = dir.join("history");
        let x: Vec<f64> = (0..50).map(f64::from).collect();
        let y1: Vec<f64> = x.iter().map(|v| v * v).collect();
        let y2: Vec<f64> = x.iter().map(|v| -v).collect();
        let many: Vec<Vec<f64>> = (0..11).map(|k| x.iter().map(|v| v * f64::from(k)).collect()).collect();
        let third = LinePlot {
            title: "more series than colours".into(),
            x_label: "step".into(),
            y_label: "value".into(),
            series: many
                .iter()
                .enumerate()
                .map(|(k, y)| Series {
                    label: format!("s{k}"),
                    x: &x,
                    y,
                })
                .collect(),
        };
        let panels = [sine_plot(&x, &y1, &y2), sine_plot(&x, &y2, &y1), third];
        // No extension: still a PNG (the temp file carries the extension).
        plot_panels(&path, &panels, (500, 900)).expect("panels");
        assert_eq!(png_size(&path), (500, 900));
        assert_eq!(only_file(&dir), "history");
        fs::remove_dir_all(&dir).expect("cleanup");
    }

    #[test]
    fn constant_nan_and_degenerate_series_do_not_panic() {
        let dir = scratch_dir("degenerate");
        let x = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0];
        let constant = [2.5; 6];
        let zeros = [0.0; 6];
        let with_nan = [1.0, f64::NAN, 3.0, f64::INFINITY, 5.0, f64::NEG_INFINITY];
        let all_nan = [f64::NAN; 6];
        let huge = [f64::MAX, -f64::MAX, 0.0, 1.0, 2.0, 3.0];
        let x_nan = [f64::NAN, 1.0, 2.0, f64::NAN, 4.0, 5.0];
        let cases: Vec<(&str, Vec<Series>)> = vec![
            (
                "constant",
                vec![Series {
                    label: "c".into(),
                    x: &x,
                    y: &constant,
                }],
            ),
            (
                "zeros",
                vec![Series {
                    label: "0".into(),
                    x: &x,
                    y: &zeros,
                }],
            ),
            (
                "nan",
                vec![Series {
                    label: "gaps".into(),
                    x: &x,
                    y: &with_nan,
                }],
            ),
            (
                "x_nan",
                vec![Series {
                    label: "".into(),
                    x: &x_nan,
                    y: &constant,
                }],
            ),
            (
                "all_nan",
                vec![Series {
                    label: "nothing".into(),
                    x: &x,
                    y: &all_nan,
                }],
            ),
            (
                "huge",
                vec![Series {
                    label: "huge".into(),
                    x: &x,
                    y: &huge,
                }],
            ),
            (
                "single",
                vec![Series {
                    label: "one".into(),
                    x: &x[..1],
                    y: &constant[..1],
                }],
            ),
            (
                "empty",
                vec![Series {
                    label: "empty".into(),
                    x: &[],
                    y: &[],
                }],
            ),
            ("no_series", vec![]),
        ];
        for (name, series) in cases {
            let path = dir.join(format!("{name}.png"));
            let plot = LinePlot {
                title: name.into(),
                x_label: "x".into(),
                y_label: "y".into(),
                series,
            };
            plot_lines(&path, &plot, (400, 300)).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(png_size(&path), (400, 300), "{name}");
        }
        let leftovers: Vec<_> = fs::read_dir(&dir)
            .expect("read_dir")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with('.'))
            .collect();
        assert!(leftovers.is_empty(), "{leftovers:?}");
        fs::remove_dir_all(&dir).expect("cleanup");
    }

    #[test]
    fn invalid_input_is_rejected_without_writing() {
        let dir = scratch_dir("invalid");
        let path = dir.join("bad.png");
        let plot = LinePlot {
            title: "t".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            series: vec![Series {
                label: "mismatch".into(),
                x: &[0.0, 1.0, 2.0],
                y: &[0.0, 1.0],
            }],
        };
        let err = plot_lines(&path, &plot, (400, 300)).expect_err("length mismatch");
        assert!(matches!(err, PlotError::InvalidInput(_)), "{err}");
        let ok = LinePlot {
            series: vec![],
            ..plot.clone()
        };
        for size in [(0, 300), (400, 0), (400, 20), (100_000, 300)] {
            let err = plot_lines(&path, &ok, size).expect_err("bad size");
            assert!(matches!(err, PlotError::InvalidInput(_)), "{size:?}: {err}");
        }
        let err = plot_panels(&path, &[ok.clone(), ok.clone(), ok], (400, 200)).expect_err("panels too small");
        assert!(matches!(err, PlotError::InvalidInput(_)), "{err}");
        let err = plot_panels(&path, &[], (400, 300)).expect_err("no panels");
        assert!(matches!(err, PlotError::InvalidInput(_)), "{err}");
        assert_eq!(fs::read_dir(&dir).expect("read_dir").count(), 0);
        fs::remove_dir_all(&dir).expect("cleanup");
    }

    #[test]
    fn write_failure_is_io_error() {
        let dir = scratch_dir("ioerr");
        let path = dir.join("missing-subdir").join("p.png");
        let plot = LinePlot {
            title: String::new(),
            x_label: "x".into(),
            y_label: "y".into(),
            series: vec![],
        };
        let err = plot_lines(&path, &plot, (200, 150)).expect_err("missing directory");
        assert!(matches!(err, PlotError::Drawing(_) | PlotError::Io(_)), "{err}");
        assert_eq!(fs::read_dir(&dir).expect("read_dir").count(), 0);
        fs::remove_dir_all(&dir).expect("cleanup");
    }

    #[test]
    fn axis_range_adds_margin_and_handles_degenerate_data() {
        assert_eq!(axis_range([0.0, 10.0].into_iter()), (-0.5, 10.5));
        assert_eq!(axis_range(std::iter::empty()), (0.0, 1.0));
        assert_eq!(axis_range([0.0, 0.0].into_iter()), (-1.0, 1.0));
        let (lo, hi) = axis_range([5.0; 3].into_iter());
        assert!((lo - 4.5).abs() < 1e-12 && (hi - 5.5).abs() < 1e-12);
        let (lo, hi) = axis_range([-2e-9; 2].into_iter());
        assert!(lo < -2e-9 && hi > -2e-9 && hi < 0.0);
        let (lo, hi) = axis_range([f64::MAX, -f64::MAX].into_iter());
        assert!(lo.is_finite() && hi.is_finite() && lo < hi);
    }

    #[test]
    fn tick_labels_are_short_and_distinct() {
        let f = tick_formatter(0.0, 1.0);
        assert_eq!(f(&0.30000000000000004), "0.3");
        assert_eq!(f(&1e-17), "0");
        assert_eq!(f(&-0.25), "-0.25");
        let f = tick_formatter(0.0, 2000.0);
        assert_eq!(f(&1500.0), "1500");
        let f = tick_formatter(0.0, 1e-6);
        assert_eq!(f(&2.5e-7), "2.5e-7");
        let f = tick_formatter(1.0, 1.000002);
        assert_ne!(f(&1.0000012), f(&1.0000014));
        let f = tick_formatter(0.0, 3e8);
        assert_eq!(f(&1.5e8), "1.5e8");
    }

    #[test]
    fn legend_avoids_the_data() {
        let rising = [(0.0, 0.0), (0.5, 0.5), (0.9, 0.9), (1.0, 1.0)];
        let pos = legend_corner(rising.into_iter(), (0.0, 1.0), (0.0, 1.0));
        assert!(matches!(pos, SeriesLabelPosition::UpperLeft));
        let falling = [(0.0, 1.0), (0.5, 0.5), (1.0, 0.0)];
        let pos = legend_corner(falling.into_iter(), (0.0, 1.0), (0.0, 1.0));
        assert!(matches!(pos, SeriesLabelPosition::UpperRight));
        let pos = legend_corner(std::iter::empty(), (0.0, 1.0), (0.0, 1.0));
        assert!(matches!(pos, SeriesLabelPosition::UpperRight));
    }

    /// A thick line's runs start at its first pixel and end at its last,
    /// one per step along, each touching or overlapping the one before (no
    /// gap across), for steep segments up, down, vertical and at 45°.
    #[test]
    fn thick_line_runs_cover_the_segment_without_gaps() {
        for (p, q) in [
            ((0, 0), (0, 7)),
            ((0, 7), (0, 0)),
            ((2, 1), (5, 40)),
            ((2, 40), (5, 1)),
            ((0, 0), (3, 3)),
            ((4, 4), (4, 4)),
        ] {
            let r: Vec<(i32, i32, i32)> = runs(p, q).collect();
            assert_eq!(r.len() as i32, q.0 - p.0 + 1, "{p:?} {q:?}");
            let (lo, hi) = (p.1.min(q.1), p.1.max(q.1));
            assert_eq!(r.iter().map(|x| x.1).min(), Some(lo), "{p:?} {q:?}");
            assert_eq!(r.iter().map(|x| x.2).max(), Some(hi), "{p:?} {q:?}");
            for (k, w) in r.iter().enumerate() {
                assert_eq!(w.0, k as i32);
                assert!(w.1 <= w.2);
            }
            for w in r.windows(2) {
                // the next run starts within one pixel of this one's rows
                assert!(w[1].1 <= w[0].2 + 1 && w[1].2 >= w[0].1 - 1, "{p:?} {q:?}: {w:?}");
            }
        }
    }

    #[test]
    fn finite_runs_break_at_non_finite_samples() {
        let x = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0];
        let y = [1.0, f64::NAN, 3.0, 4.0, f64::INFINITY, 6.0];
        let runs = finite_runs(&x, &y);
        assert_eq!(
            runs,
            vec![vec![(0.0, 1.0)], vec![(2.0, 3.0), (3.0, 4.0)], vec![(5.0, 6.0)]]
        );
    }

    #[test]
    fn damage_map_is_a_png_and_refuses_mismatched_input() {
        let dir = std::env::temp_dir().join(format!("bempd-damage-map-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let path = dir.join("d.png");
        let pts: Vec<[f64; 2]> = (0..20)
            .flat_map(|j| (0..40).map(move |i| [i as f64, j as f64]))
            .collect();
        let dmg: Vec<f64> = pts
            .iter()
            .map(|p| {
                if (p[1] - 10.0).abs() < 1.0 && p[0] > 20.0 {
                    0.5
                } else {
                    0.0
                }
            })
            .collect();
        plot_damage(&path, "test", &pts, &dmg, 1.0, 600).unwrap();
        let bytes = fs::read(&path).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        assert!(matches!(
            plot_damage(&path, "bad", &pts, &dmg[..10], 1.0, 600),
            Err(PlotError::InvalidInput(_))
        ));
        fs::remove_dir_all(&dir).unwrap();
    }
}
