//! Line plots as PNG files: the error curves, convergence and demonstration
//! figures of the analysis commands.
//!
//! This module owns the whole path from a [`Plot`] (curves, optional
//! spread bands, dashed reference lines, linear or logarithmic axes) to the
//! bytes of a PNG: cleaning the data (non-finite values, and non-positive
//! ones on a logarithmic axis, are skipped and break a curve into pieces),
//! the axis ranges and ticks ([`Axis`]), drawing with `plotters` into an
//! in-memory RGB buffer, and encoding it with `png`, written atomically
//! through [`crate::fsutil::write_atomic`].
//!
//! Text needs no system font: DejaVu Sans (`DejaVuSans.ttf` beside this
//! file, licence in `DejaVuSans-LICENSE.txt`) is compiled into the binary
//! and registered, on first use, with plotters' `ab_glyph` font support,
//! which lays text out; the glyphs themselves are drawn by this module
//! ([`Canvas`]), as plotters 0.3.7 misplaces them. The legend goes to the
//! corner the curves cross least. Nothing depends on the machine, a clock
//! or a random source, so the same plot gives the same bytes.

use std::io::{self, BufWriter};
use std::ops::Range;
use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::ranged1d::{KeyPointHint, NoDefaultFormatting, Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::FontStyle;
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{BackendColor, BackendCoord, BackendTextStyle, DrawingErrorKind};

/// One curve.
pub struct Series {
    /// Legend entry (a series with an empty name gets none).
    pub name: String,
    /// (x, y), in order of x.
    pub points: Vec<(f64, f64)>,
    /// Optional spread around the curve: (x, lo, hi), drawn as a translucent band in the series colour.
    pub band: Option<Vec<(f64, f64, f64)>>,
    /// Drawn dashed (for predictions / reference slopes) instead of solid.
    pub dashed: bool,
}

/// A figure: labelled axes, each linear or logarithmic, and its curves.
pub struct Plot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub log_x: bool,
    pub log_y: bool,
    pub series: Vec<Series>,
}

/// DejaVu Sans 2.37, unmodified (see `DejaVuSans-LICENSE.txt`).
const FONT_DATA: &[u8] = include_bytes!("DejaVuSans.ttf");
/// The family every text of a plot asks for; the embedded font is registered
/// under it (plotters' own defaults ask for it too).
const FONT: &str = "sans-serif";

/// Series colours, in order, repeated past the tenth (Tableau 10).
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Opacity of a spread band.
const BAND_ALPHA: f64 = 0.2;
/// The smallest and largest image sides accepted.
const MIN_SIZE: (u32, u32) = (200, 150);
const MAX_SIDE: u32 = 16384;

/// The colour of the `i`-th series.
fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Draws `plot` into a PNG of `width` x `height` pixels at `path`, written
/// atomically via [`crate::fsutil::write_atomic`]. Errors are one-line
/// messages naming the file (and the plot's title).
pub fn write_png(path: &Path, plot: &Plot, width: u32, height: u32) -> Result<(), String> {
    let fail = |e: String| {
        let e = e.replace('\n', " ");
        if plot.title.is_empty() {
            format!("plot {}: {e}", path.display())
        } else {
            format!("plot {:?} ({}): {e}", plot.title, path.display())
        }
    };
    let rgb = render(plot, width, height).map_err(fail)?;
    crate::fsutil::write_atomic(path, |tmp| encode_png(tmp, &rgb, width, height))
        .map_err(|e| fail(format!("cannot write the PNG: {e}")))
}

/// `plot` drawn into a `width` x `height` RGB buffer (3 bytes a pixel).
fn render(plot: &Plot, width: u32, height: u32) -> Result<Vec<u8>, String> {
    if width < MIN_SIZE.0 || height < MIN_SIZE.1 || width > MAX_SIDE || height > MAX_SIDE {
        return Err(format!(
            "{width}x{height} pixels is not a plot size (from {}x{} to {MAX_SIDE}x{MAX_SIDE})",
            MIN_SIZE.0, MIN_SIZE.1
        ));
    }
    if plot.series.is_empty() {
        return Err("no series to draw".into());
    }
    let data = Prepared::new(plot)?;
    register_font()?;
    let mut rgb = vec![255u8; width as usize * height as usize * 3];
    draw(&mut rgb, (width, height), plot, &data).map_err(|e| format!("drawing failed: {e}"))?;
    Ok(rgb)
}

/// The embedded font, parsed, for [`draw_text`]; set by [`register_font`].
static FACE: OnceLock<ab_glyph::FontRef<'static>> = OnceLock::new();

/// Registers the embedded font with plotters (which lays text out with it)
/// and keeps it for [`draw_text`] (which draws it), once per process.
fn register_font() -> Result<(), String> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        let Ok(face) = ab_glyph::FontRef::try_from_slice(FONT_DATA) else {
            return false;
        };
        let _ = FACE.set(face);
        plotters::style::register_font(FONT, FontStyle::Normal, FONT_DATA).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err("the embedded font cannot be read".into())
    }
}

/// Writes `rgb` (8-bit RGB, `width` x `height`) as a PNG file at `path`.
fn encode_png(path: &Path, rgb: &[u8], width: u32, height: u32) -> io::Result<()> {
    let file = BufWriter::new(std::fs::File::create(path)?);
    let mut enc = png::Encoder::new(file, width, height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
    let mut w = enc.write_header().map_err(io::Error::other)?;
    w.write_image_data(rgb).map_err(io::Error::other)?;
    w.finish().map_err(io::Error::other)
}

/// What is drawn of a plot: the runs of usable values of each series (a
/// skipped value ends a run) and the axes that hold them all.
struct Prepared {
    /// Per series, its runs of consecutive usable points.
    lines: Vec<Vec<Vec<(f64, f64)>>>,
    /// Per series, its runs of consecutive usable band samples.
    bands: Vec<Vec<Vec<(f64, f64, f64)>>>,
    x: Axis,
    y: Axis,
}

impl Prepared {
    fn new(plot: &Plot) -> Result<Self, String> {
        let ok_x = |v: f64| v.is_finite() && (!plot.log_x || v > 0.0);
        let ok_y = |v: f64| v.is_finite() && (!plot.log_y || v > 0.0);
        let lines: Vec<_> = plot
            .series
            .iter()
            .map(|s| runs(&s.points, |&(x, y)| ok_x(x) && ok_y(y)))
            .collect();
        let bands: Vec<_> = plot
            .series
            .iter()
            .map(|s| {
                let band = s.band.as_deref().unwrap_or_default();
                runs(band, |&(x, lo, hi)| ok_x(x) && ok_y(lo) && ok_y(hi))
            })
            .collect();
        let xs = lines.iter().flatten().flatten().map(|p| p.0);
        let xs = xs.chain(bands.iter().flatten().flatten().map(|b| b.0));
        let ys = lines.iter().flatten().flatten().map(|p| p.1);
        let ys = ys.chain(bands.iter().flatten().flatten().flat_map(|b| [b.1, b.2]));
        let (Some(xr), Some(yr)) = (min_max(xs), min_max(ys)) else {
            return Err(format!(
                "no point to draw: every point has a non-finite x or y{}{}",
                if plot.log_x {
                    ", or x <= 0 on the logarithmic x axis"
                } else {
                    ""
                },
                if plot.log_y {
                    ", or y <= 0 on the logarithmic y axis"
                } else {
                    ""
                },
            ));
        };
        let x = Axis::around(xr, plot.log_x).ok_or("the x values span too wide a range")?;
        let y = Axis::around(yr, plot.log_y).ok_or("the y values span too wide a range")?;
        Ok(Self { lines, bands, x, y })
    }
}

/// The maximal runs of consecutive items of `items` that pass `ok`.
fn runs<T: Copy>(items: &[T], ok: impl Fn(&T) -> bool) -> Vec<Vec<T>> {
    let mut out: Vec<Vec<T>> = Vec::new();
    let mut current = Vec::new();
    for item in items {
        if ok(item) {
            current.push(*item);
        } else if !current.is_empty() {
            out.push(std::mem::take(&mut current));
        }
    }
    if !current.is_empty() {
        out.push(current);
    }
    out
}

/// The smallest and largest of `values`, or `None` if there are none.
fn min_max(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// One axis: its range and whether it is logarithmic (base 10). It is its
/// own plotters coordinate, so the mapping, the ticks and their labels are
/// under this module's control.
#[derive(Clone, Debug)]
struct Axis {
    lo: f64,
    hi: f64,
    log: bool,
}

impl Axis {
    /// The axis holding `min..=max` with a margin of 5% of the span on each
    /// side (measured in decades on a logarithmic axis); a single value (or
    /// a span below a billionth of the values) gets a span of its own.
    /// `None` if the range overflows.
    fn around((min, max): (f64, f64), log: bool) -> Option<Self> {
        let (a, b) = if log {
            (min.log10(), max.log10())
        } else {
            (min, max)
        };
        let (a, b) = if b - a <= 1e-9 * a.abs().max(b.abs()) {
            let mid = a + (b - a) / 2.0;
            (mid, mid)
        } else {
            (a, b)
        };
        let span = b - a;
        let margin = if span > 0.0 {
            0.05 * span
        } else if log {
            0.25
        } else {
            (0.1 * a.abs()).max(1e-3)
        };
        let (a, b) = (a - margin, b + margin);
        // A logarithmic margin stays within the normal doubles.
        let (a, b) = if log {
            (a.max(-307.0), b.min(308.0))
        } else {
            (a, b)
        };
        let (lo, hi) = if log {
            (10f64.powf(a), 10f64.powf(b))
        } else {
            (a, b)
        };
        let usable = lo.is_finite() && hi.is_finite() && (hi - lo).is_finite() && lo < hi;
        (usable && (!log || lo > 0.0)).then_some(Self { lo, hi, log })
    }

    /// `v` where the axis is linear: itself, or its logarithm.
    fn linear(&self, v: f64) -> f64 {
        if self.log { v.log10() } else { v }
    }

    /// Where `v` falls on the axis: 0 at its start, 1 at its end.
    fn fraction(&self, v: f64) -> f64 {
        let (a, b) = (self.linear(self.lo), self.linear(self.hi));
        (self.linear(v) - a) / (b - a)
    }
}

impl Ranged for Axis {
    type FormatOption = NoDefaultFormatting;
    type ValueType = f64;

    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        let (a, b) = (self.linear(self.lo), self.linear(self.hi));
        // Clamped so that a stray value cannot overflow the pixel arithmetic.
        let t = ((self.linear(*v) - a) / (b - a)).clamp(-8.0, 9.0);
        (f64::from(limit.0) + t * f64::from(limit.1 - limit.0)).round() as i32
    }

    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        let max = hint.max_num_points();
        let light = hint.weight().allow_light_points();
        if self.log
            && let Some(ticks) = log_ticks(self.lo, self.hi, max, light)
        {
            return ticks;
        }
        let mut ticks = RangedCoordf64::from(self.lo..self.hi).key_points(hint);
        // Snap rounding residue (1e-17 for 0) to zero.
        if let [first, second, ..] = ticks[..] {
            let step = (second - first).abs();
            ticks
                .iter_mut()
                .filter(|v| v.abs() < step * 1e-6)
                .for_each(|v| *v = 0.0);
        }
        ticks
    }

    fn range(&self) -> Range<f64> {
        self.lo..self.hi
    }
}

impl ValueFormatter<f64> for Axis {
    fn format(v: &f64) -> String {
        tick_label(*v)
    }
    fn format_ext(&self, v: &f64) -> String {
        tick_label(*v)
    }
}

/// Tick positions on a logarithmic axis over `lo..=hi`, at most `max`:
/// powers of ten when at least three fall in the range (every k-th if there
/// are too many), otherwise 1, 2 and 5 times them if that gives three or
/// more; with `light`, all of 1..9 times a power of ten when they fit.
/// `None` when the range is too narrow for any of these (the caller then
/// ticks it linearly).
fn log_ticks(lo: f64, hi: f64, max: usize, light: bool) -> Option<Vec<f64>> {
    let k0 = (lo.log10() - 1e-9).floor() as i32;
    let k1 = (hi.log10() + 1e-9).ceil() as i32;
    let within = |v: &f64| *v >= lo * (1.0 - 1e-9) && *v <= hi * (1.0 + 1e-9);
    let ticks = |mantissas: &[f64], every: i32| -> Vec<f64> {
        (k0..=k1)
            .filter(|k| k.rem_euclid(every) == 0)
            .flat_map(|k| mantissas.iter().map(move |m| m * 10f64.powi(k)))
            .filter(within)
            .collect()
    };
    let decades = ticks(&[1.0], 1);
    let fine = ticks(&[1.0, 2.0, 5.0], 1);
    let bold = if decades.len() >= 3 {
        let every = decades.len().div_ceil(max.max(1)) as i32;
        ticks(&[1.0], every)
    } else if fine.len() >= 3 && fine.len() <= max {
        fine
    } else if decades.len() >= 2 {
        decades
    } else {
        return None;
    };
    if light {
        let all = ticks(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0], 1);
        if all.len() <= max {
            return Some(all);
        }
    }
    Some(bold)
}

/// A tick label: up to 6 significant digits, trailing zeros dropped;
/// scientific notation (`1e-4`, `2.5e6`) below 1e-3 and from 1e5.
fn tick_label(v: f64) -> String {
    fn trim(s: &str) -> &str {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.')
        } else {
            s
        }
    }
    if v == 0.0 || !v.is_finite() {
        return if v == 0.0 { "0".into() } else { v.to_string() };
    }
    let a = v.abs();
    if (1e-3..1e5).contains(&a) {
        let decimals = (5 - a.log10().floor() as i32).max(0) as usize;
        trim(&format!("{v:.decimals$}")).to_string()
    } else {
        let s = format!("{v:.5e}");
        let (mantissa, exp) = s.split_once('e').unwrap_or((&s, "0"));
        format!("{}e{exp}", trim(mantissa))
    }
}

/// Text sizes and line widths for an image of `height` pixels (tuned at 500).
struct Sizes {
    title: u32,
    label: u32,
    tick: u32,
    stroke: u32,
}

impl Sizes {
    fn for_height(height: u32) -> Self {
        let s = (f64::from(height) / 500.0).clamp(0.6, 4.0);
        let px = |v: f64| (v * s).round().max(1.0) as u32;
        Self {
            title: px(22.0),
            label: px(17.0),
            tick: px(14.0),
            stroke: px(2.0),
        }
    }
}

type BitmapError = <BitMapBackend<'static> as DrawingBackend>::ErrorType;
type DrawResult = Result<(), DrawingAreaErrorKind<BitmapError>>;
type Chart<'a, 'b> = ChartContext<'a, Canvas<'b>, Cartesian2d<Axis, Axis>>;

/// The bitmap backend with text drawn by this module: plotters 0.3.7's
/// `ab_glyph` renderer ignores each glyph's left side bearing (uneven
/// letter spacing) and sets the baseline too high in the box it lays out.
/// Everything else goes to the bitmap backend unchanged.
struct Canvas<'a>(BitMapBackend<'a>);

impl DrawingBackend for Canvas<'_> {
    type ErrorType = BitmapError;

    fn get_size(&self) -> (u32, u32) {
        self.0.get_size()
    }
    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<BitmapError>> {
        self.0.ensure_prepared()
    }
    fn present(&mut self) -> Result<(), DrawingErrorKind<BitmapError>> {
        self.0.present()
    }
    fn draw_pixel(
        &mut self,
        p: BackendCoord,
        c: BackendColor,
    ) -> Result<(), DrawingErrorKind<BitmapError>> {
        self.0.draw_pixel(p, c)
    }
    fn draw_line<S: plotters_backend::BackendStyle>(
        &mut self,
        a: BackendCoord,
        b: BackendCoord,
        s: &S,
    ) -> Result<(), DrawingErrorKind<BitmapError>> {
        self.0.draw_line(a, b, s)
    }
    fn draw_rect<S: plotters_backend::BackendStyle>(
        &mut self,
        a: BackendCoord,
        b: BackendCoord,
        s: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<BitmapError>> {
        self.0.draw_rect(a, b, s, fill)
    }
    fn draw_path<S: plotters_backend::BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        s: &S,
    ) -> Result<(), DrawingErrorKind<BitmapError>> {
        self.0.draw_path(path, s)
    }
    fn draw_circle<S: plotters_backend::BackendStyle>(
        &mut self,
        c: BackendCoord,
        r: u32,
        s: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<BitmapError>> {
        self.0.draw_circle(c, r, s, fill)
    }
    fn fill_polygon<S: plotters_backend::BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        s: &S,
    ) -> Result<(), DrawingErrorKind<BitmapError>> {
        self.0.fill_polygon(vert, s)
    }
    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), DrawingErrorKind<BitmapError>> {
        self.0.blit_bitmap(pos, size, src)
    }
    fn draw_text<S: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &S,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<BitmapError>> {
        draw_text(&mut self.0, text, style, pos)
    }
}

/// Draws `text` with the embedded font in the box plotters laid out for it
/// (`style.layout_box`: the sum of the glyph advances by `size / 1.24`),
/// placed at `pos` by the style's anchor and turned by its transform, as
/// plotters' default does; capitals are centred in the box's height.
fn draw_text<S: BackendTextStyle>(
    canvas: &mut BitMapBackend,
    text: &str,
    style: &S,
    pos: BackendCoord,
) -> Result<(), DrawingErrorKind<BitmapError>> {
    use ab_glyph::{Font, ScaleFont};
    let colour = style.color();
    let Some(face) = FACE.get().filter(|_| colour.alpha > 0.0) else {
        return Ok(());
    };
    let ((x0, y0), (x1, y1)) = style
        .layout_box(text)
        .map_err(|e| DrawingErrorKind::FontError(Box::new(e)))?;
    let (w, h) = (x1 - x0, y1 - y0);
    let dx = match style.anchor().h_pos {
        HPos::Left => 0,
        HPos::Right => -w,
        HPos::Center => -w / 2,
    };
    let dy = match style.anchor().v_pos {
        VPos::Top => 0,
        VPos::Bottom => -h,
        VPos::Center => -h / 2,
    };
    let font = face.as_scaled(style.size() as f32);
    let cap = font
        .outline_glyph(font.scaled_glyph('H'))
        .map_or(font.ascent() * 0.75, |o| -o.px_bounds().min.y);
    let baseline = (h as f32 + cap) / 2.0;
    let (trans, (cw, ch)) = (style.transform(), canvas.get_size());
    let (mut caret, mut prev) = (0f32, None);
    for c in text.chars() {
        let id = font.glyph_id(c);
        caret += prev.map_or(0.0, |p| font.kern(p, id));
        prev = Some(id);
        let glyph = id.with_scale_and_position(font.scale(), ab_glyph::point(caret, baseline));
        caret += font.h_advance(id);
        let Some(outline) = font.outline_glyph(glyph) else {
            continue;
        };
        let min = outline.px_bounds().min;
        let mut coverage = Vec::new();
        outline
            .draw(|x, y, a| coverage.push((min.x as i32 + x as i32, min.y as i32 + y as i32, a)));
        for (x, y, a) in coverage.into_iter().filter(|c| c.2 > 0.0) {
            let (x, y) = trans.transform(x + dx, y + dy);
            let (x, y) = (pos.0 + x, pos.1 + y);
            if x >= 0 && y >= 0 && (x as u32) < cw && (y as u32) < ch {
                let alpha = colour.alpha * f64::from(a.min(1.0));
                canvas.draw_pixel(
                    (x, y),
                    BackendColor {
                        alpha,
                        rgb: colour.rgb,
                    },
                )?;
            }
        }
    }
    Ok(())
}

/// Draws the whole figure into `rgb`.
fn draw(rgb: &mut [u8], (w, h): (u32, u32), plot: &Plot, data: &Prepared) -> DrawResult {
    let sz = Sizes::for_height(h);
    let root = Canvas(BitMapBackend::with_buffer(rgb, (w, h))).into_drawing_area();
    root.fill(&WHITE)?;
    let mut builder = ChartBuilder::on(&root);
    builder
        .margin(sz.tick * 3 / 2)
        .x_label_area_size(sz.tick * 2 + sz.label * 2)
        .y_label_area_size(sz.tick * 4 + sz.label * 2);
    if !plot.title.is_empty() {
        builder.caption(&plot.title, (FONT, sz.title));
    }
    let mut chart = builder.build_cartesian_2d(data.x.clone(), data.y.clone())?;
    chart
        .configure_mesh()
        .x_desc(&plot.x_label)
        .y_desc(&plot.y_label)
        .label_style((FONT, sz.tick))
        .axis_desc_style((FONT, sz.label))
        .bold_line_style(RGBColor(215, 215, 215))
        .light_line_style(RGBColor(240, 240, 240))
        .draw()?;
    for (i, runs) in data.bands.iter().enumerate() {
        let fill = colour(i).mix(BAND_ALPHA).filled();
        chart.draw_series(runs.iter().filter(|r| r.len() >= 2).map(|r| {
            let upper = r.iter().map(|&(x, _, hi)| (x, hi));
            let lower = r.iter().rev().map(|&(x, lo, _)| (x, lo));
            Polygon::new(upper.chain(lower).collect::<Vec<_>>(), fill)
        }))?;
    }
    for (i, s) in plot.series.iter().enumerate() {
        draw_series(&mut chart, i, s, &data.lines[i], sz.stroke)?;
    }
    if plot.series.iter().any(|s| !s.name.is_empty()) {
        chart
            .configure_series_labels()
            .position(legend_corner(data))
            .background_style(WHITE.mix(0.9))
            .border_style(RGBColor(150, 150, 150))
            .label_font((FONT, sz.tick))
            .legend_area_size(dashes(sz.stroke).2 as u32 + sz.tick / 2)
            .draw()?;
    }
    root.present()
}

/// The corner of the plotting area that the curves and band edges cross
/// least (sampled along each segment), where the legend goes; ties go to
/// upper right, upper left, lower right, lower left, in that order.
fn legend_corner(data: &Prepared) -> SeriesLabelPosition {
    use SeriesLabelPosition::{LowerLeft, LowerRight, UpperLeft, UpperRight};
    let mut counts = [0usize; 4];
    let mut path = |points: &mut dyn Iterator<Item = (f64, f64)>| {
        let mut prev: Option<(f64, f64)> = None;
        for (x, y) in points {
            let p = (data.x.fraction(x), data.y.fraction(y));
            let from = prev.unwrap_or(p);
            // The segment from the previous point, that point excluded.
            for k in if prev.is_some() { 1..=8 } else { 8..=8 } {
                let t = f64::from(k) / 8.0;
                let (fx, fy) = (from.0 + t * (p.0 - from.0), from.1 + t * (p.1 - from.1));
                let column = if fx >= 0.6 {
                    0
                } else if fx <= 0.4 {
                    1
                } else {
                    continue;
                };
                let row = if fy >= 0.5 { 0 } else { 2 };
                counts[row + column] += 1;
            }
            prev = Some(p);
        }
    };
    for run in data.lines.iter().flatten() {
        path(&mut run.iter().copied());
    }
    for run in data.bands.iter().flatten() {
        path(&mut run.iter().map(|b| (b.0, b.1)));
        path(&mut run.iter().map(|b| (b.0, b.2)));
    }
    let best = (0..4).min_by_key(|&i| counts[i]).unwrap_or(0);
    [UpperRight, UpperLeft, LowerRight, LowerLeft][best].clone()
}

/// Dash length, gap and legend sample length, in pixels, for lines
/// `stroke` pixels wide: the sample shows two dashes of a dashed line.
fn dashes(stroke: u32) -> (i32, i32, i32) {
    let (dash, gap) = (stroke as i32 * 5, stroke as i32 * 3);
    (dash, gap, 2 * dash + gap)
}

/// Draws the `i`-th series' curve (`runs`; a lone point as a dot) with its
/// legend entry: a line sample in its colour and dash style, on a patch of
/// its band colour if it has a band.
fn draw_series<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    i: usize,
    s: &Series,
    runs: &[Vec<(f64, f64)>],
    stroke: u32,
) -> DrawResult {
    let style = colour(i).stroke_width(stroke);
    let band = if s.band.is_some() {
        colour(i).mix(BAND_ALPHA)
    } else {
        TRANSPARENT
    };
    let (dash, gap, len) = dashes(stroke);
    let dots = runs
        .iter()
        .filter(|r| r.len() == 1)
        .map(|r| Circle::new(r[0], stroke * 2, style.filled()));
    chart.draw_series(dots)?;
    let runs = runs.iter().filter(|r| r.len() >= 2);
    let anno = if s.dashed {
        chart.draw_series(runs.map(|r| DashedPathElement::new(r.clone(), dash, gap, style)))?
    } else {
        chart.draw_series(runs.map(|r| PathElement::new(r.clone(), style)))?
    };
    if s.name.is_empty() {
        return Ok(());
    }
    anno.label(&s.name);
    let patch = move |(x, y): (i32, i32)| {
        EmptyElement::at((x, y))
            + Rectangle::new(
                [(0, -(stroke as i32) * 3), (len, stroke as i32 * 3)],
                band.filled(),
            )
    };
    if s.dashed {
        anno.legend(move |c| {
            patch(c) + DashedPathElement::new(vec![(0, 0), (len, 0)], dash, gap, style)
        });
    } else {
        anno.legend(move |c| patch(c) + PathElement::new(vec![(0, 0), (len, 0)], style));
    }
    Ok(())
}

#[cfg(test)]
#[path = "plot_tests.rs"]
mod tests;
