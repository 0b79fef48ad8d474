use super::*;

/// Two runs' columns: errors, torques, surfaces, weights and bounds as smooth
/// curves of time (and a chattering torque), 1 kHz for `n` ticks.
fn runs(n: usize) -> Vec<(String, RunColumns)> {
    let t: Vec<f64> = (0..n).map(|k| k as f64 * 1e-3).collect();
    let side = |scale: f64| {
        let mut cols = vec![("t_s".to_string(), t.clone())];
        for j in 1..=2 {
            let f = j as f64 * scale;
            cols.push((format!("e{j}"), t.iter().map(|t| 0.3 * f * (t * 2.0).sin()).collect()));
            let chatter = |k: usize| if k.is_multiple_of(2) { 5.0 } else { -5.0 };
            cols.push((
                format!("tau{j}"),
                t.iter().enumerate().map(|(k, t)| 4.0 * f * t + chatter(k)).collect(),
            ));
            cols.push((format!("s{j}"), t.iter().map(|t| f * (3.0 * t).cos()).collect()));
            cols.push((
                format!("f_ext{j}"),
                t.iter().map(|t| 10.0 * (1.0 - (std::f64::consts::PI * t / 3.0).cos())).collect(),
            ));
            for r in 1..=RULES {
                cols.push((
                    format!("theta_r{r}_j{j}"),
                    t.iter().map(|t| 0.01 * r as f64 + 0.1 * f * t).collect(),
                ));
            }
        }
        cols.push(("w_hat".to_string(), t.iter().map(|t| scale * t).collect()));
        Columns::from_named(cols)
    };
    ["nftsm", "pd", "pdd", "dff", "ntsm", "ftsm"]
        .iter()
        .enumerate()
        .map(|(i, k)| (k.to_string(), PerRole { master: side(1.0 + i as f64 * 0.1), slave: side(0.5) }))
        .collect()
}

fn figures(n: usize) -> (Vec<(String, RunColumns)>, Vec<PaperFigure>) {
    let runs = runs(n);
    let figs = {
        let refs: Vec<(String, &RunColumns)> = runs.iter().map(|(k, r)| (k.clone(), r)).collect();
        paper_figures(&refs, 1e-3)
    };
    (runs, figs)
}

#[test]
fn every_figure_of_the_paper_is_drawn_under_its_number_with_its_legend() {
    let (_, figs) = figures(600);
    let numbers: Vec<u8> = figs.iter().map(|f| f.spec.number).collect();
    assert_eq!(numbers, (2..=22).collect::<Vec<u8>>());
    for f in &figs {
        let legend: Vec<&str> =
            f.chart.curves.iter().filter(|c| c.in_legend).map(|c| c.label.as_str()).collect();
        match f.spec.number {
            2 => assert_eq!(legend, ["F_h1 = F_h2"]),
            21 => assert_eq!(legend, ["wm1 = wm2"]),
            22 => assert_eq!(legend, ["ws1 = ws2"]),
            17 => assert_eq!(legend, ["mtau1 mean", "mtau2 mean"]),
            18 => assert_eq!(legend, ["stau1 mean", "stau2 mean"]),
            19 | 20 => assert_eq!(legend.len(), 10),
            _ => assert_eq!(legend, f.spec.legend, "Fig. {}", f.spec.number),
        }
    }
}

/// The paper's convention (MODEL §8): the master's error negated, the
/// slave's as it is, and the caption says so.
#[test]
fn the_error_figures_plot_master_minus_slave() {
    let (runs, figs) = figures(600);
    let fig = |n: u8| figs.iter().find(|f| f.spec.number == n).expect("figure");
    let pd = &runs[1].1;
    let e1 = pd.master.get("e1").expect("e1");
    assert_eq!(fig(3).chart.curves[0].y, e1.iter().map(|v| -v).collect::<Vec<_>>());
    assert_eq!(fig(4).chart.curves[0].y, pd.slave.get("e1").expect("e1"));
    assert!(fig(3).caption.contains("q_m − q_s(t − T_s)"), "{}", fig(3).caption);
    assert!(fig(4).caption.contains("q_m(t − T_m) − q_s"), "{}", fig(4).caption);
}

/// Each figure's CSV has `t_s` and one column per curve, named as drawn, and
/// holds exactly the curves' values; every value lies inside the figure's axes,
/// and the x axis ends with a tick at the run's end.
#[test]
fn each_csv_is_what_its_figure_draws_and_the_data_lie_inside_the_axes() {
    let (_, figs) = figures(6000);
    for f in &figs {
        let csv = f.csv();
        let mut lines = csv.lines();
        let header: Vec<&str> = lines.next().expect("header").split(',').collect();
        assert_eq!(header[0], "t_s");
        let labels: Vec<&str> = f.chart.curves.iter().map(|c| c.label.as_str()).collect();
        assert_eq!(&header[1..], labels.as_slice(), "{}", f.stem);
        for l in f.spec.legend.iter().filter(|_| f.spec.number != 21 && f.spec.number != 22) {
            assert!(
                header.iter().any(|h| h.split(" = ").any(|p| p == *l || p == format!("{l} mean")))
                    || header.contains(l),
                "{}: {l}",
                f.stem
            );
        }
        for (i, line) in lines.enumerate() {
            let cells: Vec<f64> = line.split(',').map(|c| c.parse().expect("number")).collect();
            assert_eq!(cells[0], f.chart.t[i]);
            for (c, v) in f.chart.curves.iter().zip(&cells[1..]) {
                assert!(c.y[i] == *v || (c.y[i].is_nan() && v.is_nan()), "{} row {i}", f.stem);
                assert!(*v >= f.chart.y.lo && *v <= f.chart.y.hi, "{}: {v} outside {:?}", f.stem, f.chart.y);
            }
        }
        assert_eq!(f.chart.x.hi, 6.0, "{}", f.stem);
        assert_eq!(f.chart.x.ticks().last().copied(), Some(6.0));
    }
}

/// The figure draws its CSV: the SVG's data polylines, in order, are the
/// CSV's columns mapped to pixels by one affine map per axis, within a pixel.
#[test]
fn the_svg_draws_the_csv_within_a_pixel() {
    let (_, figs) = figures(6000);
    let dir = tempfile::tempdir().expect("tmp");
    write(dir.path(), &figs).expect("write");
    for f in figs.iter().filter(|f| [3, 16, 17, 19].contains(&f.spec.number)) {
        let svg = std::fs::read_to_string(dir.path().join(format!("{}.svg", f.stem))).expect("svg");
        let polylines: Vec<Vec<(f64, f64)>> = svg
            .split("<polyline")
            .skip(1)
            .filter_map(|p| {
                let pts = p.split("points=\"").nth(1)?.split('"').next()?;
                let v: Vec<(f64, f64)> = pts
                    .split_whitespace()
                    .filter_map(|xy| {
                        let (x, y) = xy.split_once(',')?;
                        Some((x.parse().ok()?, y.parse().ok()?))
                    })
                    .collect();
                (v.len() > 2).then_some(v)
            })
            .collect();
        assert_eq!(polylines.len(), f.chart.curves.len(), "{}: one polyline a curve", f.stem);
        // One map for the whole figure, from its axes' ends to the pixels of
        // the first curve's extremes.
        let data: Vec<(f64, f64)> =
            f.chart.curves.iter().flat_map(|c| f.chart.t.iter().copied().zip(c.y.iter().copied())).collect();
        let pixels: Vec<(f64, f64)> = polylines.iter().flatten().copied().collect();
        assert_eq!(data.len(), pixels.len(), "{}: every point drawn", f.stem);
        let fit = |d: Vec<f64>, p: Vec<f64>| {
            let n = d.len() as f64;
            let (md, mp) = (d.iter().sum::<f64>() / n, p.iter().sum::<f64>() / n);
            let cov: f64 = d.iter().zip(&p).map(|(a, b)| (a - md) * (b - mp)).sum();
            let var: f64 = d.iter().map(|a| (a - md) * (a - md)).sum();
            let slope = cov / var;
            d.iter().zip(&p).map(|(a, b)| (mp + slope * (a - md) - b).abs()).fold(0.0, f64::max)
        };
        let worst_x = fit(data.iter().map(|p| p.0).collect(), pixels.iter().map(|p| p.0).collect());
        let worst_y = fit(data.iter().map(|p| p.1).collect(), pixels.iter().map(|p| p.1).collect());
        assert!(worst_x <= 1.0 && worst_y <= 1.0, "{}: {worst_x} {worst_y} px", f.stem);
    }
}

#[test]
fn a_moving_mean_smooths_chattering_and_keeps_a_constant() {
    assert_eq!(moving_mean(&[2.0; 7], 3), vec![2.0; 7]);
    let chatter: Vec<f64> = (0..100usize).map(|k| if k.is_multiple_of(2) { 11.0 } else { -11.0 }).collect();
    let m = moving_mean(&chatter, 51);
    assert!(m[10..90].iter().all(|v| v.abs() < 0.5), "{:?}", &m[10..20]);
}

#[test]
fn a_figure_agrees_when_the_papers_axis_is_the_one_its_data_give() {
    let a = Axis { lo: -0.8, hi: 0.6, step: 0.2 };
    assert_eq!(fit(a, (-0.78, 0.45)), Fit::Agrees);
    assert_eq!(fit(a, (-0.78, 0.31)), Fit::Inside);
    assert_eq!(fit(a, (-0.5, 0.5)), Fit::Inside);
    assert_eq!(fit(a, (-1.11, 1.02)), Fit::Outside);
}
