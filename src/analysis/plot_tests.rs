//! Tests of [`super`]: the PNGs it writes (series colours, bands, legend,
//! log ticks) and its errors (no positive value, empty or degenerate input,
//! bad sizes, unwritable paths).

use super::*;

fn series(name: &str, points: Vec<(f64, f64)>) -> Series {
    Series {
        name: name.into(),
        points,
        band: None,
        dashed: false,
    }
}

fn plot(log: bool, series: Vec<Series>) -> Plot {
    Plot {
        title: "RMSE against time".into(),
        x_label: "time (s)".into(),
        y_label: "RMSE".into(),
        log_x: log,
        log_y: log,
        series,
    }
}

/// A measured curve with its spread and a dashed prediction, log-log.
fn error_curves() -> Plot {
    let t: Vec<f64> = (0..12).map(|i| 0.5 * 2f64.powi(i)).collect();
    let mut measured = series(
        "measured",
        t.iter().map(|&t| (t, 0.3 * t.powf(-0.33))).collect(),
    );
    measured.band = Some(
        t.iter()
            .map(|&t| (t, 0.2 * t.powf(-0.33), 0.45 * t.powf(-0.33)))
            .collect(),
    );
    let mut predicted = series(
        "predicted t^-1/3",
        t.iter().map(|&t| (t, 0.25 * t.powf(-1.0 / 3.0))).collect(),
    );
    predicted.dashed = true;
    plot(true, vec![measured, predicted])
}

/// Decodes a PNG file: (width, height, RGB bytes).
fn decode(path: &Path) -> (u32, u32, Vec<u8>) {
    let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    let mut reader = png::Decoder::new(file).read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

fn count(rgb: &[u8], near: [u8; 3], tolerance: u8) -> usize {
    rgb.chunks_exact(3)
        .filter(|p| p.iter().zip(near).all(|(&a, b)| a.abs_diff(b) <= tolerance))
        .count()
}

#[test]
fn log_log_plot_with_band_is_a_png_with_the_series_colours() {
    let d = tempfile::tempdir().unwrap();
    let path = d.path().join("curves.png");
    write_png(&path, &error_curves(), 800, 500).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    let (w, h, rgb) = decode(&path);
    assert_eq!((w, h), (800, 500));
    assert!(
        rgb.chunks_exact(3).any(|p| p != &rgb[..3]),
        "a single flat colour"
    );
    for i in 0..2 {
        let RGBColor(r, g, b) = colour(i);
        assert!(count(&rgb, [r, g, b], 0) > 100, "series {i} colour missing");
    }
    // The band: the first colour at 20% over white.
    let RGBColor(r, g, b) = colour(0);
    let tint = |c: u8| (f64::from(c) * BAND_ALPHA + 255.0 * (1.0 - BAND_ALPHA)).round() as u8;
    assert!(
        count(&rgb, [tint(r), tint(g), tint(b)], 3) > 1000,
        "band missing"
    );
    // Text was drawn: dark grey to black pixels (labels, ticks).
    assert!(count(&rgb, [0, 0, 0], 60) > 500, "no text");
    // Deterministic: the same plot gives the same bytes.
    let again = d.path().join("again.png");
    write_png(&again, &error_curves(), 800, 500).unwrap();
    assert_eq!(std::fs::read(&again).unwrap(), bytes);
    assert_eq!(
        std::fs::read_dir(d.path()).unwrap().count(),
        2,
        "temporary file left"
    );
}

#[test]
fn no_positive_value_on_a_log_axis_is_an_error_naming_plot_and_file() {
    let d = tempfile::tempdir().unwrap();
    let path = d.path().join("bad.png");
    let p = plot(
        true,
        vec![series(
            "zero",
            vec![(1.0, 0.0), (2.0, -1.0), (3.0, f64::NAN)],
        )],
    );
    let e = write_png(&path, &p, 800, 500).unwrap_err();
    assert!(
        e.contains("RMSE against time") && e.contains("bad.png"),
        "{e}"
    );
    assert!(e.contains("logarithmic y axis") && !e.contains('\n'), "{e}");
    assert!(!path.exists());
    // The same values on linear axes plot.
    write_png(&path, &plot(false, p.series), 800, 500).unwrap();
}

#[test]
fn an_empty_series_list_is_an_error() {
    let d = tempfile::tempdir().unwrap();
    let path = d.path().join("empty.png");
    let e = write_png(&path, &plot(false, vec![]), 800, 500).unwrap_err();
    assert!(e.contains("no series") && e.contains("empty.png"), "{e}");
    let e = write_png(&path, &plot(false, vec![series("none", vec![])]), 800, 500).unwrap_err();
    assert!(e.contains("no point to draw"), "{e}");
    assert!(!path.exists());
}

#[test]
fn nan_values_are_skipped_and_split_the_curve() {
    let pts = vec![
        (1.0, 1.0),
        (2.0, f64::NAN),
        (3.0, 3.0),
        (4.0, 4.0),
        (f64::INFINITY, 9.0),
    ];
    let p = plot(false, vec![series("gappy", pts)]);
    let data = Prepared::new(&p).unwrap();
    assert_eq!(
        data.lines[0],
        vec![vec![(1.0, 1.0)], vec![(3.0, 3.0), (4.0, 4.0)]]
    );
    assert!(data.y.lo < 1.0 && data.y.lo > 0.8 && data.y.hi > 4.0 && data.y.hi < 4.2);
    let d = tempfile::tempdir().unwrap();
    write_png(&d.path().join("nan.png"), &p, 800, 500).unwrap();
    let (_, _, rgb) = decode(&d.path().join("nan.png"));
    let RGBColor(r, g, b) = colour(0);
    assert!(count(&rgb, [r, g, b], 0) > 50);
}

#[test]
fn one_point_per_series_and_many_series_plot() {
    let d = tempfile::tempdir().unwrap();
    let many = (0..12)
        .map(|i| series(&format!("s{i}"), vec![(1.0, f64::from(i + 1))]))
        .collect();
    write_png(&d.path().join("one.png"), &plot(true, many), 800, 500).unwrap();
    let lone = plot(false, vec![series("", vec![(0.0, 0.0)])]);
    write_png(&d.path().join("lone.png"), &lone, 320, 200).unwrap();
}

#[test]
fn bad_sizes_and_unwritable_paths_are_named() {
    let p = error_curves();
    let e = write_png(Path::new("/nonexistent-dir/x.png"), &p, 800, 500).unwrap_err();
    assert!(
        e.contains("/nonexistent-dir/x.png") && e.contains("cannot write"),
        "{e}"
    );
    let e = write_png(Path::new("tiny.png"), &p, 10, 10).unwrap_err();
    assert!(e.contains("tiny.png") && e.contains("10x10"), "{e}");
}

#[test]
fn axis_ranges_include_bands_with_a_margin() {
    let mut s = series("a", vec![(1.0, 1.0), (100.0, 0.01)]);
    s.band = Some(vec![(0.1, 1e-4, 10.0), (1000.0, -1.0, 1.0)]);
    let data = Prepared::new(&plot(true, vec![s])).unwrap();
    // x 0.1..100 (1000 is skipped with its lo <= 0), y 1e-4..10: 5% of the decades.
    let close = |a: f64, b: f64| (a / b - 1.0).abs() < 1e-9;
    assert!(close(data.x.lo, 0.1 / 10f64.powf(0.15)) && close(data.x.hi, 100.0 * 10f64.powf(0.15)));
    assert!(close(data.y.lo, 1e-4 / 10f64.powf(0.25)) && close(data.y.hi, 10.0 * 10f64.powf(0.25)));
}

#[test]
fn the_legend_goes_to_the_emptiest_corner() {
    let corner = |points: Vec<(f64, f64)>| {
        let data = Prepared::new(&plot(false, vec![series("s", points)])).unwrap();
        format!("{:?}", legend_corner(&data))
    };
    assert_eq!(corner(vec![(0.0, 1.0), (1.0, 0.0)]), "UpperRight");
    assert_eq!(corner(vec![(0.0, 0.0), (1.0, 1.0)]), "UpperLeft");
    assert_eq!(
        corner(vec![(0.0, 1.0), (0.5, 1.0), (1.0, 1.0), (1.0, 0.0)]),
        "LowerLeft"
    );
}

#[test]
fn degenerate_ranges_plot_or_fail_cleanly() {
    let d = tempfile::tempdir().unwrap();
    let path = d.path().join("r.png");
    let flat = vec![(1.0, 1.0), (1.0 + 1e-15, 1.0 + 1e-15), (2.0, 1.0)];
    write_png(
        &path,
        &plot(false, vec![series("flat", flat.clone())]),
        400,
        300,
    )
    .unwrap();
    write_png(&path, &plot(true, vec![series("flat", flat)]), 400, 300).unwrap();
    let wide = vec![(0.0, -1.7e308), (1.0, 1.7e308)];
    let e = write_png(&path, &plot(false, vec![series("wide", wide)]), 400, 300).unwrap_err();
    assert!(e.contains("too wide"), "{e}");
    let tiny = vec![(1e-300, 1e-300), (1e300, 1e300)];
    write_png(&path, &plot(true, vec![series("tiny", tiny)]), 400, 300).unwrap();
}
#[test]
fn log_ticks_and_labels() {
    assert_eq!(
        log_ticks(0.5, 2e3, 10, false).unwrap(),
        vec![1.0, 10.0, 100.0, 1000.0]
    );
    let thinned = log_ticks(1e-12, 1e12, 10, false).unwrap();
    assert!(thinned.len() <= 10 && thinned.len() >= 5, "{thinned:?}");
    assert_eq!(
        log_ticks(0.8, 12.0, 10, false).unwrap(),
        vec![1.0, 2.0, 5.0, 10.0]
    );
    assert_eq!(log_ticks(2.0, 4.0, 10, false), None);
    assert_eq!(log_ticks(0.5, 20.0, 100, true).unwrap().len(), 5 + 9 + 2);
    let labels: Vec<_> = [
        0.0,
        1e-4,
        0.001,
        0.30000000000000004,
        2.5,
        100.0,
        12345.678,
        1e5,
        -2.5e6,
    ]
    .iter()
    .map(|&v| tick_label(v))
    .collect();
    assert_eq!(
        labels,
        [
            "0", "1e-4", "0.001", "0.3", "2.5", "100", "12345.7", "1e5", "-2.5e6"
        ]
    );
}
