//! PNG line plots with plotters (bitmap backend, pure Rust).
//!
//! Text is drawn with ab_glyph from DejaVu Sans, bundled in `solver/data/fonts/`
//! (Bitstream Vera licence, `LICENSE-DejaVu.txt` beside it), so no system font
//! library (fontconfig/freetype) is needed at build or run time.

use std::path::Path;
use std::sync::OnceLock;

use plotters::prelude::*;
use plotters::style::FontStyle;

use super::ReportError;

/// One curve: a name for the legend and its (x, y) points.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    /// Draw a 1 px line instead of 2 px: plotters joins the segments of a thick line
    /// with miters, which on a noisy series (a measured trace, a residual) shoot
    /// spikes far beyond the data, even out of the panel.
    pub thin: bool,
    /// Draw each point as a dot, without a line: a scatter (points in no order,
    /// e.g. a Latin hypercube's).
    pub markers: bool,
}

impl Series {
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>) -> Series {
        Series {
            name: name.into(),
            points,
            thin: false,
            markers: false,
        }
    }

    /// The same series drawn 1 px wide (see [`Series::thin`]).
    pub fn thin(self) -> Series {
        Series { thin: true, ..self }
    }

    /// The same series drawn as dots (see [`Series::markers`]).
    pub fn markers(self) -> Series {
        Series {
            markers: true,
            ..self
        }
    }
}

/// A plot: title, axis labels, curves.
#[derive(Clone, Debug, PartialEq)]
pub struct Plot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
}

const FONT: &str = "sans-serif";
static FONT_BYTES: &[u8] = include_bytes!("../../data/fonts/DejaVuSans.ttf");

fn ensure_font() -> Result<(), String> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES)
                .map_err(|_| "the bundled font DejaVuSans.ttf is not a valid font".to_string())
        })
        .clone()
}

const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

/// Axis range of the finite values with a 5 % margin (a flat series gets ±1).
fn range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if lo > hi {
        return None;
    }
    let pad = if hi > lo { 0.05 * (hi - lo) } else { 1.0 };
    Some((lo - pad, hi + pad))
}

/// The corner whose box (35 % of the width, 30 % of the height) holds the fewest
/// curve points, so the legend hides as little of the data as possible.
fn legend_corner(p: &Plot, (x0, x1): (f64, f64), (y0, y1): (f64, f64)) -> SeriesLabelPosition {
    let (w, h) = (x1 - x0, y1 - y0);
    let corners = [
        (SeriesLabelPosition::UpperRight, true, true),
        (SeriesLabelPosition::UpperLeft, false, true),
        (SeriesLabelPosition::LowerRight, true, false),
        (SeriesLabelPosition::LowerLeft, false, false),
    ];
    let count = |right: bool, upper: bool| {
        p.series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|(x, y)| {
                let in_x = if right {
                    *x > x1 - 0.35 * w
                } else {
                    *x < x0 + 0.35 * w
                };
                let in_y = if upper {
                    *y > y1 - 0.3 * h
                } else {
                    *y < y0 + 0.3 * h
                };
                in_x && in_y
            })
            .count()
    };
    corners
        .into_iter()
        .min_by_key(|(_, right, upper)| count(*right, *upper))
        .map_or(SeriesLabelPosition::UpperRight, |c| c.0)
}

/// Width of every plot [px]; the height is 650 for one panel, 400 per panel else.
const WIDTH: u32 = 1000;

/// Draws the panels into an RGB buffer and encodes it as PNG in memory, so the
/// file can be written in one atomic piece.
fn render(panels: &[Plot]) -> Result<Vec<u8>, String> {
    ensure_font()?;
    if panels.is_empty() {
        return Err("nothing to plot (no panels)".into());
    }
    let height = if panels.len() == 1 {
        650
    } else {
        400 * panels.len() as u32
    };
    let mut rgb = vec![0u8; WIDTH as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (WIDTH, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        for (area, p) in root.split_evenly((panels.len(), 1)).iter().zip(panels) {
            draw_panel(area, p)?;
        }
        root.present().map_err(|e| e.to_string())?;
    }
    let mut png_bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut png_bytes, WIDTH, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    // What the image crate's PNG encoder (plotters' file backend) used: adaptive
    // filtering, default compression; the files stay as small as they were.
    encoder.set_compression(png::Compression::Default);
    encoder.set_filter(png::FilterType::Sub);
    encoder.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
    let mut writer = encoder.write_header().map_err(|e| e.to_string())?;
    writer.write_image_data(&rgb).map_err(|e| e.to_string())?;
    writer.finish().map_err(|e| e.to_string())?;
    Ok(png_bytes)
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    p: &Plot,
) -> Result<(), String> {
    let xs = p.series.iter().flat_map(|s| s.points.iter().map(|q| q.0));
    let ys = p.series.iter().flat_map(|s| s.points.iter().map(|q| q.1));
    let (Some((x0, x1)), Some((y0, y1))) = (range(xs), range(ys)) else {
        return Err(format!("{}: nothing to plot (no finite points)", p.title));
    };
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, (FONT, 24))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(65)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(&p.x_label)
        .y_desc(&p.y_label)
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 17))
        .draw()
        .map_err(|e| e.to_string())?;
    for (i, s) in p.series.iter().enumerate() {
        let color = COLORS[i % COLORS.len()];
        let width = if s.thin { 1 } else { 2 };
        let finite = s
            .points
            .iter()
            .cloned()
            .filter(|q| q.0.is_finite() && q.1.is_finite());
        let drawn = if s.markers {
            chart.draw_series(finite.map(|q| Circle::new(q, 4, color.filled())))
        } else {
            chart.draw_series(LineSeries::new(finite, color.stroke_width(width)))
        };
        drawn
            .map_err(|e| e.to_string())?
            .label(&s.name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(width))
            });
    }
    chart
        .configure_series_labels()
        .label_font((FONT, 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(legend_corner(p, (x0, x1), (y0, y1)))
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(())
}

/// Draws the plot into `path` atomically (`crate::io::atomic`): the PNG is
/// encoded in memory and written through a temporary file renamed over the
/// target once complete, so `path` holds the old plot or the new one, whole.
pub fn write_png(path: &Path, p: &Plot) -> Result<(), ReportError> {
    write_png_panels(path, std::slice::from_ref(p))
}

/// Like [`write_png`], with the panels stacked top to bottom.
pub fn write_png_panels(path: &Path, panels: &[Plot]) -> Result<(), ReportError> {
    let bytes = render(panels).map_err(|message| ReportError::Plot {
        path: path.display().to_string(),
        message,
    })?;
    Ok(crate::io::write_atomic(path, &bytes)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_a_png_and_refuses_an_empty_plot() {
        let d = std::env::temp_dir().join(format!("armsim-plot-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let p = Plot {
            title: "sim 1: passive flexion".into(),
            x_label: "elbow flexion angle [deg]".into(),
            y_label: "moment [N m]".into(),
            series: vec![Series::new(
                "moment",
                (0..100)
                    .map(|i| (i as f64, (i as f64 / 10.0).sin()))
                    .collect(),
            )],
        };
        let path = d.join("plot.png");
        write_png(&path, &p).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
        // A whole file ends with the IEND chunk: length 0, type, its fixed CRC.
        assert_eq!(
            &bytes[bytes.len() - 12..],
            b"\0\0\0\0IEND\xae\x42\x60\x82",
            "IEND last"
        );
        assert!(
            bytes.len() > 5000,
            "a 1000x650 plot with text: {} bytes",
            bytes.len()
        );
        let empty = Plot {
            series: vec![Series::new("none", vec![(f64::NAN, 1.0)])],
            ..p
        };
        let e = write_png(&d.join("empty.png"), &empty)
            .unwrap_err()
            .to_string();
        assert!(e.contains("nothing to plot"), "{e}");
        assert!(!d.join("empty.png").exists());
        let leftovers = std::fs::read_dir(&d)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
            .count();
        assert_eq!(leftovers, 0);
        let _ = std::fs::remove_dir_all(&d);
    }
}
