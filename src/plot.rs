//! Figures of a run in the style of the paper's Figs. 3–7: (a) point
//! trajectories in the image, (b) the error vector s − s*, (c) translational
//! and (d) rotational velocities. Each is written as PNG and SVG.

use crate::board::PointName;
use crate::config::Scenario;
use crate::observe::Observation;
use crate::sim::IterationRecord;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Once;

const SIZE: (u32, u32) = (800, 600);
const FONT: &str = "sans-serif";

/// The bitmap backend draws text with a font registered once from the
/// `epaint_default_fonts` crate, so no system font is needed.
fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // A font that fails to parse only loses the PNG labels.
        let _ = plotters::style::register_font(
            FONT,
            FontStyle::Normal,
            epaint_default_fonts::UBUNTU_LIGHT,
        );
    });
}

type FigureError = (PathBuf, String);

/// What the run figures draw, gathered one iteration at a time: the plotted
/// series and nothing else (13 numbers and one pixel a seen point per
/// iteration, ≈ 0.8 kB for 45 points), so that a long run does not hold its
/// iterations' observations, reports and matrices.
#[derive(Debug, Clone, Default)]
pub struct FigureTrace {
    iterations: Vec<f64>,
    /// The six features' errors, while every iteration has six.
    errors: Option<Vec<[f64; 6]>>,
    error_norms: Vec<f64>,
    velocities: Vec<[f64; 6]>,
    trajectories: BTreeMap<PointName, Vec<(f64, f64)>>,
    /// The camera centre c*tc in the desired frame, per iteration.
    centres: Vec<[f64; 3]>,
}

impl FigureTrace {
    /// Add one iteration.
    pub fn push(&mut self, record: &IterationRecord) {
        let law = &record.report.law;
        if self.iterations.is_empty() {
            self.errors = Some(Vec::new());
        }
        self.iterations.push(record.iteration as f64);
        match (&mut self.errors, law.error6()) {
            (Some(errors), Some(e)) => errors.push(e.into()),
            (errors, _) => *errors = None,
        }
        self.error_norms.push(law.error.norm());
        self.velocities.push(law.velocity.into());
        self.centres
            .push(record.desired_from_current.translation.vector.into());
        for p in &record.observation.points {
            self.trajectories
                .entry(p.name)
                .or_default()
                .push((p.pixel.x, p.pixel.y));
        }
    }
}

/// Write the four figures into `dir`; returns the files written.
pub fn write_figures(
    dir: &Path,
    scenario: &Scenario,
    desired: &Observation,
    trace: &FigureTrace,
) -> Result<Vec<PathBuf>, FigureError> {
    register_font();
    let mut written = Vec::new();
    let iterations = &trace.iterations;
    let velocity = |i: usize| -> Vec<f64> { trace.velocities.iter().map(|v| v[i]).collect() };
    let error_names = match &scenario.stages.control {
        crate::control::ControlConfig::VirtualSphere(_) => {
            ["s1x", "s1y", "s1z", "θux", "θuy", "θuz"]
        }
        crate::control::ControlConfig::Pbvs(_) => ["tx", "ty", "tz", "θux", "θuy", "θuz"],
        crate::control::ControlConfig::Classic25d(_) => ["x", "y", "log ρ", "θux", "θuy", "θuz"],
        crate::control::ControlConfig::VirtualSphere2d(_) => {
            ["s1x", "s1y", "s1z", "θ̂ux", "θ̂uy", "θ̂uz"]
        }
        _ => ["e0", "e1", "e2", "e3", "e4", "e5"],
    };
    // Six features: one line each; more (image-based laws): their norm.
    let errors: Vec<(String, Vec<f64>)> = match &trace.errors {
        Some(errors) => (0..6)
            .map(|i| {
                (
                    error_names[i].to_string(),
                    errors.iter().map(|e| e[i]).collect(),
                )
            })
            .collect(),
        None => vec![("‖s − s*‖".to_string(), trace.error_norms.clone())],
    };
    // (file stem, title, y label, named series)
    type Chart<'a> = (&'a str, String, &'a str, Vec<(String, Vec<f64>)>);
    let charts: [Chart; 3] = [
        (
            "errors",
            format!("{}: (b) errors s − s*", scenario.name),
            "s − s*",
            errors,
        ),
        (
            "translational_velocity",
            format!("{}: (c) translational velocities", scenario.name),
            "v (m/s)",
            ["vx", "vy", "vz"]
                .iter()
                .enumerate()
                .map(|(i, n)| (n.to_string(), velocity(i)))
                .collect(),
        ),
        (
            "rotational_velocity",
            format!("{}: (d) rotational velocities", scenario.name),
            "ω (rad/s)",
            ["ωx", "ωy", "ωz"]
                .iter()
                .enumerate()
                .map(|(i, n)| (n.to_string(), velocity(i + 3)))
                .collect(),
        ),
    ];

    let size = scenario.true_camera.size();
    let title = format!("{}: (a) image trajectories", scenario.name);
    let stem = dir.join("image_trajectories");
    let figure = TrajectorySpec {
        title: &title,
        size: (size.width, size.height),
        paths: &trace.trajectories,
        desired,
    };
    written.extend(both_backends(&stem, &figure)?);
    for (name, title, y_label, series) in &charts {
        let figure = LineSpec {
            title,
            x_label: "iteration",
            y_label,
            x: iterations,
            series,
        };
        written.extend(both_backends(&dir.join(name), &figure)?);
    }
    let title = format!("{}: camera trajectory in the desired frame", scenario.name);
    let scene = CameraScene::new(scenario, &trace.centres);
    let figure = SceneSpec {
        title: &title,
        scene: &scene,
    };
    written.extend(both_backends(&dir.join("camera_trajectory"), &figure)?);
    Ok(written)
}

/// What the camera-trajectory figure shows, in the desired camera frame
/// (m): the camera centre's path, the board's outline, and a frustum (apex
/// at the centre, a rectangle at `FRUSTUM_DEPTH` along the optical axis) at
/// the start and at the goal.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraScene {
    /// c*tc at each iteration.
    pub path: Vec<[f64; 3]>,
    /// The board's outer corners (its points' bounding box), closed.
    pub board: Vec<[f64; 3]>,
    /// The start camera's frustum: apex, then the rectangle's corners.
    pub start: [[f64; 3]; 5],
    /// The goal (desired) camera's frustum.
    pub goal: [[f64; 3]; 5],
}

/// The frustum's depth, as a fraction of d*, and its half-width and
/// half-height as fractions of its depth (a 4:3 symbol, not the field of
/// view, which for catadioptric and fisheye cameras exceeds 180°).
const FRUSTUM: (f64, f64, f64) = (0.15, 0.5, 0.375);

impl CameraScene {
    /// The scene of `scenario` with the camera centres `path`.
    pub fn new(scenario: &Scenario, path: &[[f64; 3]]) -> Self {
        let to_desired = scenario.desired_from_board();
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in scenario.board.points() {
            for i in 0..2 {
                lo[i] = lo[i].min(p.p_board[i]);
                hi[i] = hi[i].max(p.p_board[i]);
            }
        }
        let board = [
            [lo[0], lo[1]],
            [hi[0], lo[1]],
            [hi[0], hi[1]],
            [lo[0], hi[1]],
            [lo[0], lo[1]],
        ]
        .iter()
        .map(|&[x, y]| {
            (to_desired * nalgebra::Point3::new(x, y, 0.0))
                .coords
                .into()
        })
        .collect();
        let frustum = |pose: &crate::geometry::Pose| -> [[f64; 3]; 5] {
            let depth = FRUSTUM.0 * scenario.desired_depth;
            let (w, h) = (FRUSTUM.1 * depth, FRUSTUM.2 * depth);
            let at = |x: f64, y: f64, z: f64| (pose * nalgebra::Point3::new(x, y, z)).coords.into();
            [
                at(0.0, 0.0, 0.0),
                at(-w, -h, depth),
                at(w, -h, depth),
                at(w, h, depth),
                at(-w, h, depth),
            ]
        };
        Self {
            path: path.to_vec(),
            board,
            start: frustum(&scenario.desired_from_start),
            goal: frustum(&crate::geometry::Pose::identity()),
        }
    }

    /// Every point drawn.
    fn points(&self) -> impl Iterator<Item = &[f64; 3]> {
        self.path
            .iter()
            .chain(&self.board)
            .chain(&self.start)
            .chain(&self.goal)
    }
}

/// The camera trajectory in 3D.
struct SceneSpec<'a> {
    title: &'a str,
    scene: &'a CameraScene,
}

impl Figure for SceneSpec<'_> {
    fn draw_on<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        area.fill(&WHITE).map_err(err)?;
        // Drawn as (x, −y, z): the image's up is the figure's up. One span
        // on every axis, so that the geometry is not stretched.
        let plot = |p: &[f64; 3]| (p[0], -p[1], p[2]);
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for p in self
            .scene
            .points()
            .filter(|p| p.iter().all(|x| x.is_finite()))
        {
            let q = plot(p);
            for (i, v) in [q.0, q.1, q.2].into_iter().enumerate() {
                lo[i] = lo[i].min(v);
                hi[i] = hi[i].max(v);
            }
        }
        let span = (0..3).map(|i| hi[i] - lo[i]).fold(0.1, f64::max) * 1.1;
        let range = |i: usize| {
            let mid = 0.5 * (lo[i] + hi[i]);
            (mid - span / 2.0)..(mid + span / 2.0)
        };
        let (_, height) = area.dim_in_pixel();
        area.draw(&Text::new(
            "m, in the desired camera frame: x, −y (the image's up) and z (the optical axis), one scale",
            (12, height as i32 - 22),
            (FONT, 13).into_font(),
        ))
        .map_err(err)?;
        let mut chart = ChartBuilder::on(area)
            .caption(self.title, (FONT, 20))
            .margin(16)
            .build_cartesian_3d(range(0), range(1), range(2))
            .map_err(err)?;
        chart.with_projection(|mut p| {
            p.pitch = 0.3;
            p.yaw = -0.6;
            p.scale = 0.85;
            p.into_matrix()
        });
        chart
            .configure_axes()
            .label_style((FONT, 12))
            .light_grid_style(BLACK.mix(0.1))
            .max_light_lines(3)
            .draw()
            .map_err(err)?;
        let line = |points: &[[f64; 3]]| points.iter().map(plot).collect::<Vec<_>>();
        chart
            .draw_series(std::iter::once(PathElement::new(
                line(&self.scene.board),
                BLACK.stroke_width(2),
            )))
            .map_err(err)?
            .label("board")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
        for (frustum, colour, label) in [
            (&self.scene.start, palette(3), "camera at the start"),
            (&self.scene.goal, palette(2), "camera at the goal"),
        ] {
            let [apex, a, b, c, d] = *frustum;
            let edges = [
                vec![a, b, c, d, a],
                vec![apex, a],
                vec![apex, b],
                vec![apex, c],
                vec![apex, d],
            ];
            chart
                .draw_series(
                    edges
                        .iter()
                        .map(|e| PathElement::new(line(e), colour.stroke_width(2))),
                )
                .map_err(err)?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
        }
        chart
            .draw_series(LineSeries::new(
                self.scene.path.iter().map(plot),
                palette(0).stroke_width(2),
            ))
            .map_err(err)?
            .label("camera centre")
            .legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], palette(0).stroke_width(2))
            });
        // Upper left: the right holds the tallest axis's labels.
        draw_legend_at(&mut chart, SeriesLabelPosition::UpperLeft)
    }
}

/// The cumulative distribution of corner errors, one line per noise level
/// and refinement, as `corner_accuracy.{png,svg}` in `dir`.
pub fn write_corner_figure(
    dir: &Path,
    name: &str,
    runs: &[crate::accuracy::AccuracyRun],
) -> Result<Vec<PathBuf>, FigureError> {
    register_font();
    let max = runs
        .iter()
        .map(|r| r.max())
        .fold(0.0, crate::finite::max_or_nan)
        .clamp(0.05, 0.6);
    let x: Vec<f64> = (0..=200).map(|i| max * i as f64 / 200.0).collect();
    let series: Vec<(String, Vec<f64>)> = runs
        .iter()
        .map(|r| {
            let n = r.errors.len().max(1) as f64;
            let cdf = x
                .iter()
                .map(|t| r.errors.iter().filter(|e| e.error_px <= *t).count() as f64 / n)
                .collect();
            (format!("σ = {}, {:?}", r.noise_sigma, r.refinement), cdf)
        })
        .collect();
    let title = format!("{name}: corner error, fraction ≤ x");
    let figure = LineSpec {
        title: &title,
        x_label: "corner error (px)",
        y_label: "fraction of corners",
        x: &x,
        series: &series,
    };
    both_backends(&dir.join("corner_accuracy"), &figure)
}

/// Reprojection residuals (detected minus reprojected, px) of a
/// calibration, one series per solver, as `reprojection_residuals.{png,svg}`
/// in `dir`.
pub fn write_residual_figure(
    dir: &Path,
    name: &str,
    series: &[(String, Vec<(f64, f64)>)],
) -> Result<Vec<PathBuf>, FigureError> {
    register_font();
    let title = format!("{name}: reprojection residuals");
    both_backends(
        &dir.join("reprojection_residuals"),
        &ScatterSpec {
            title: &title,
            series,
        },
    )
}

/// Filled dots for the first series, rings for the others, so that clouds
/// that coincide stay visible.
fn marker<C>(series: usize, at: C, color: RGBColor) -> Circle<C, i32> {
    if series == 0 {
        Circle::new(at, 2, color.filled())
    } else {
        Circle::new(at, 4, color.stroke_width(1))
    }
}

/// Residual clouds on equal axes.
struct ScatterSpec<'a> {
    title: &'a str,
    series: &'a [(String, Vec<(f64, f64)>)],
}

impl Figure for ScatterSpec<'_> {
    fn draw_on<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        area.fill(&WHITE).map_err(err)?;
        let extent = self
            .series
            .iter()
            .flat_map(|(_, p)| p.iter().map(|(x, y)| x.abs().max(y.abs())))
            .filter(|v| v.is_finite())
            .fold(0.0f64, f64::max)
            .max(1e-3)
            * 1.1;
        let mut chart = ChartBuilder::on(area)
            .caption(self.title, (FONT, 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(-extent * 4.0 / 3.0..extent * 4.0 / 3.0, -extent..extent)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("Δu (px)")
            .y_desc("Δv (px)")
            .label_style((FONT, 14))
            .draw()
            .map_err(err)?;
        for (i, (label, points)) in self.series.iter().enumerate() {
            let color = palette(i);
            chart
                .draw_series(
                    points
                        .iter()
                        .filter(|(x, y)| x.is_finite() && y.is_finite())
                        .map(move |&p| marker(i, p, color)),
                )
                .map_err(err)?
                .label(label.as_str())
                .legend(move |(x, y)| marker(i, (x + 10, y), color));
        }
        draw_legend(&mut chart)
    }
}

/// Values per bin, one line per series through the bins that have a value,
/// as `stem.{png,svg}` in `dir`.
pub fn write_binned_figure(
    dir: &Path,
    stem: &str,
    labels: (&str, &str, &str),
    x: &[f64],
    series: &[(String, Vec<Option<f64>>)],
) -> Result<Vec<PathBuf>, FigureError> {
    register_font();
    let (title, x_label, y_label) = labels;
    both_backends(
        &dir.join(stem),
        &BinnedSpec {
            title,
            x_label,
            y_label,
            x,
            series,
        },
    )
}

/// Lines over bins with gaps.
struct BinnedSpec<'a> {
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    x: &'a [f64],
    series: &'a [(String, Vec<Option<f64>>)],
}

impl Figure for BinnedSpec<'_> {
    fn draw_on<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        area.fill(&WHITE).map_err(err)?;
        let values = || {
            self.series
                .iter()
                .flat_map(|(_, v)| v.iter().flatten().copied())
        };
        let hi = values().filter(|v| v.is_finite()).fold(1.0f64, f64::max) * 1.05;
        let lo = values().filter(|v| v.is_finite()).fold(0.0f64, f64::min);
        let x_max = self.x.last().copied().unwrap_or(1.0) + self.x.first().copied().unwrap_or(0.0);
        let mut chart = ChartBuilder::on(area)
            .caption(self.title, (FONT, 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..x_max.max(1e-9), lo..hi)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(self.x_label)
            .y_desc(self.y_label)
            .label_style((FONT, 14))
            .draw()
            .map_err(err)?;
        for (i, (name, ys)) in self.series.iter().enumerate() {
            let color = palette(i);
            let points: Vec<(f64, f64)> = self
                .x
                .iter()
                .zip(ys)
                .filter_map(|(x, y)| y.filter(|y| y.is_finite()).map(|y| (*x, y)))
                .collect();
            chart
                .draw_series(LineSeries::new(points.clone(), color.stroke_width(2)))
                .map_err(err)?
                .label(name.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
            chart
                .draw_series(
                    points
                        .into_iter()
                        .map(|p| Circle::new(p, 3, color.filled())),
                )
                .map_err(err)?;
        }
        draw_legend(&mut chart)
    }
}

/// One figure, drawable on any plotters backend.
trait Figure {
    fn draw_on<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

/// Draw `figure` into `stem.png` and `stem.svg`.
fn both_backends(stem: &Path, figure: &impl Figure) -> Result<Vec<PathBuf>, FigureError> {
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    {
        let area = BitMapBackend::new(&png, SIZE).into_drawing_area();
        figure.draw_on(&area).map_err(|m| (png.clone(), m))?;
        area.present().map_err(|e| (png.clone(), e.to_string()))?;
    }
    {
        let area = SVGBackend::new(&svg, SIZE).into_drawing_area();
        figure.draw_on(&area).map_err(|m| (svg.clone(), m))?;
        area.present().map_err(|e| (svg.clone(), e.to_string()))?;
    }
    Ok(vec![png, svg])
}

/// Time series against the iteration.
struct LineSpec<'a> {
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    x: &'a [f64],
    series: &'a [(String, Vec<f64>)],
}

/// Point paths in the image, with start and desired positions.
struct TrajectorySpec<'a> {
    title: &'a str,
    size: (u32, u32),
    paths: &'a BTreeMap<PointName, Vec<(f64, f64)>>,
    desired: &'a Observation,
}

fn palette(i: usize) -> RGBColor {
    const COLORS: [RGBColor; 10] = [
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
    COLORS[i % COLORS.len()]
}

impl Figure for LineSpec<'_> {
    fn draw_on<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let spec = self;
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        area.fill(&WHITE).map_err(err)?;
        let x_max = spec.x.last().copied().filter(|x| *x > 0.0).unwrap_or(1.0);
        let (mut lo, mut hi) = spec
            .series
            .iter()
            .flat_map(|(_, ys)| ys.iter().copied())
            .filter(|y| y.is_finite())
            .fold((0.0f64, 0.0f64), |(lo, hi), y| (lo.min(y), hi.max(y)));
        if hi - lo < 1e-12 {
            lo -= 1.0;
            hi += 1.0;
        }
        let pad = 0.05 * (hi - lo);
        let mut chart = ChartBuilder::on(area)
            .caption(spec.title, (FONT, 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..x_max, (lo - pad)..(hi + pad))
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(spec.x_label)
            .y_desc(spec.y_label)
            .label_style((FONT, 14))
            .draw()
            .map_err(err)?;
        for (i, (name, ys)) in spec.series.iter().enumerate() {
            let color = palette(i);
            chart
                .draw_series(LineSeries::new(
                    spec.x.iter().copied().zip(ys.iter().copied()),
                    color.stroke_width(2),
                ))
                .map_err(err)?
                .label(name.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        draw_legend(&mut chart)
    }
}

impl Figure for TrajectorySpec<'_> {
    fn draw_on<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let spec = self;
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        area.fill(&WHITE).map_err(err)?;
        let (w, h) = (spec.size.0 as f64, spec.size.1 as f64);
        // v grows downwards, as in the image.
        let mut chart = ChartBuilder::on(area)
            .caption(spec.title, (FONT, 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(-0.5..(w - 0.5), (h - 0.5)..-0.5)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("u (px)")
            .y_desc("v (px)")
            .label_style((FONT, 14))
            .draw()
            .map_err(err)?;
        for path in spec.paths.values() {
            chart
                .draw_series(LineSeries::new(
                    path.iter().copied(),
                    palette(0).stroke_width(1),
                ))
                .map_err(err)?;
        }
        let starts = spec.paths.values().filter_map(|p| p.first().copied());
        chart
            .draw_series(starts.map(|p| Circle::new(p, 3, palette(3).stroke_width(1))))
            .map_err(err)?
            .label("start")
            .legend(|(x, y)| Circle::new((x + 10, y), 3, palette(3).stroke_width(1)));
        let goals = spec.desired.points.iter().map(|p| (p.pixel.x, p.pixel.y));
        chart
            .draw_series(goals.map(|p| Cross::new(p, 4, palette(2).stroke_width(2))))
            .map_err(err)?
            .label("desired")
            .legend(|(x, y)| Cross::new((x + 10, y), 4, palette(2).stroke_width(2)));
        draw_legend(&mut chart)
    }
}

/// The legend box of every figure: white, framed, 14 pt, at plotters'
/// default place (middle right).
fn draw_legend<'a, DB, CT>(chart: &mut ChartContext<'a, DB, CT>) -> Result<(), String>
where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate,
{
    draw_legend_at(chart, SeriesLabelPosition::MiddleRight)
}

/// [`draw_legend`] at `position`.
fn draw_legend_at<'a, DB, CT>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> Result<(), String>
where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate,
{
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font((FONT, 14))
        .draw()
        .map_err(|e| e.to_string())
}

/// Values per category, one series per group, each value a dot, on a
/// logarithmic axis, as `stem.{png,svg}` in `dir`: the study's error
/// distributions ([`crate::study`]), a category a variant and a group an
/// experiment. Values that are not finite and positive are left out.
pub fn write_strip_figure(
    dir: &Path,
    stem: &str,
    labels: (&str, &str),
    categories: &[String],
    groups: &[(String, Vec<Vec<f64>>)],
) -> Result<Vec<PathBuf>, FigureError> {
    register_font();
    let (title, y_label) = labels;
    both_backends(
        &dir.join(stem),
        &StripSpec {
            title,
            y_label,
            categories,
            groups,
        },
    )
}

/// Dots per category and group on a log axis.
struct StripSpec<'a> {
    title: &'a str,
    y_label: &'a str,
    categories: &'a [String],
    groups: &'a [(String, Vec<Vec<f64>>)],
}

impl Figure for StripSpec<'_> {
    fn draw_on<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        area.fill(&WHITE).map_err(err)?;
        let shown = |v: &f64| v.is_finite() && *v > 0.0;
        let values = || {
            self.groups
                .iter()
                .flat_map(|(_, per)| per.iter().flatten().copied())
                .filter(shown)
        };
        let lo = values().fold(f64::INFINITY, f64::min);
        let hi = values().fold(0.0f64, f64::max);
        let (lo, hi) = if lo.is_finite() && hi > 0.0 {
            (lo / 1.5, hi * 1.5)
        } else {
            (1e-3, 1.0)
        };
        let n = self.categories.len().max(1);
        let categories = self.categories;
        let mut chart = ChartBuilder::on(area)
            .caption(self.title, (FONT, 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(-0.5..(n as f64 - 0.5), (lo..hi).log_scale())
            .map_err(err)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(n)
            .x_label_formatter(&|x| {
                let i = x.round();
                if (x - i).abs() < 1e-6 && i >= 0.0 {
                    categories.get(i as usize).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            })
            .y_desc(self.y_label)
            .label_style((FONT, 12))
            .draw()
            .map_err(err)?;
        let width = 0.7 / self.groups.len().max(1) as f64;
        for (g, (name, per_category)) in self.groups.iter().enumerate() {
            let color = palette(g);
            let offset = (g as f64 - 0.5 * (self.groups.len() as f64 - 1.0)) * width;
            let points: Vec<(f64, f64)> = per_category
                .iter()
                .enumerate()
                .flat_map(|(c, values)| {
                    values
                        .iter()
                        .copied()
                        .filter(shown)
                        .map(move |v| (c as f64 + offset, v))
                })
                .collect();
            chart
                .draw_series(
                    points
                        .into_iter()
                        .map(|p| Circle::new(p, 3, color.filled())),
                )
                .map_err(err)?
                .label(name.as_str())
                .legend(move |(x, y)| Circle::new((x + 10, y), 3, color.filled()));
        }
        draw_legend(&mut chart)
    }
}

/// `image` with each tag of `tags` drawn on it: its outline, its corners
/// k = 0..3 in red, green, blue and orange with their numbers
/// ([`crate::conventions::tag_corner_order`]), and its id at its centre.
/// Pixels (u, v) are drawn at column u, row v
/// ([`crate::conventions::pixel_centre`]).
pub fn draw_tags(
    image: &crate::render::GrayImage,
    tags: &[crate::detect::TagDetection],
) -> Result<image::RgbImage, String> {
    register_font();
    let (width, height) = image.dimensions();
    let mut rgb = image::DynamicImage::ImageLuma8(image.clone()).to_rgb8();
    {
        let root = BitMapBackend::with_buffer(rgb.as_mut(), (width, height)).into_drawing_area();
        let at = |p: &crate::camera::Pixel| (p.x.round() as i32, p.y.round() as i32);
        const CORNER: [RGBColor; 4] = [
            RGBColor(230, 30, 30),
            RGBColor(30, 180, 30),
            RGBColor(40, 90, 240),
            RGBColor(240, 150, 0),
        ];
        // Labels scale with the tag, within what stays legible.
        for tag in tags {
            let side = (tag.corners[0] - tag.corners[1]).norm();
            let size = (side / 4.0).clamp(10.0, 28.0);
            let radius = (side / 12.0).clamp(2.0, 6.0) as i32;
            let mut outline: Vec<(i32, i32)> = tag.corners.iter().map(at).collect();
            outline.push(outline[0]);
            root.draw(&PathElement::new(outline, YELLOW.stroke_width(2)))
                .map_err(|e| e.to_string())?;
            for (k, corner) in tag.corners.iter().enumerate() {
                let colour = CORNER[k];
                root.draw(&Circle::new(at(corner), radius, colour.filled()))
                    .map_err(|e| e.to_string())?;
                let (u, v) = at(corner);
                root.draw(&Text::new(
                    k.to_string(),
                    (u + 5, v + 3),
                    (FONT, size * 0.8).into_font().color(&colour),
                ))
                .map_err(|e| e.to_string())?;
            }
            let (u, v) = at(&tag.centre);
            root.draw(&Text::new(
                tag.id.to_string(),
                (u - (size * 0.3) as i32, v - (size * 0.5) as i32),
                (FONT, size).into_font().color(&MAGENTA),
            ))
            .map_err(|e| e.to_string())?;
        }
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(rgb)
}

/// One frame of a run's video: the image (or a white frame of `size` for
/// geometry runs), each point's trail so far as a thin line, the desired
/// positions as green rings and the points seen now as red dots, and
/// `caption` at the top left. Pixels (u, v) are drawn at column u, row v
/// ([`crate::conventions::pixel_centre`]).
pub fn draw_servo_frame(
    image: Option<&crate::render::GrayImage>,
    size: (u32, u32),
    desired: &[crate::observe::ImagePoint],
    current: &[crate::observe::ImagePoint],
    trails: &BTreeMap<PointName, Vec<crate::camera::Pixel>>,
    caption: &str,
) -> Result<image::RgbImage, String> {
    register_font();
    let mut rgb = match image {
        Some(image) => image::DynamicImage::ImageLuma8(image.clone()).to_rgb8(),
        None => image::RgbImage::from_pixel(size.0, size.1, image::Rgb([255, 255, 255])),
    };
    let (width, height) = rgb.dimensions();
    {
        let root = BitMapBackend::with_buffer(rgb.as_mut(), (width, height)).into_drawing_area();
        let at = |p: &crate::camera::Pixel| (p.x.round() as i32, p.y.round() as i32);
        // Marks scale with the image: 1304 px wide gives 4 px dots.
        let unit = (f64::from(width.max(height)) / 320.0).clamp(2.0, 8.0);
        let trail_colour = RGBColor(40, 110, 230);
        for trail in trails.values().filter(|t| t.len() > 1) {
            let line: Vec<(i32, i32)> = trail.iter().map(at).collect();
            root.draw(&PathElement::new(line, trail_colour.stroke_width(1)))
                .map_err(|e| e.to_string())?;
        }
        let green = RGBColor(20, 170, 60);
        for p in desired {
            root.draw(&Circle::new(
                at(&p.pixel),
                (1.6 * unit) as i32,
                green.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?;
        }
        let red = RGBColor(220, 30, 30);
        for p in current {
            root.draw(&Circle::new(at(&p.pixel), unit as i32, red.filled()))
                .map_err(|e| e.to_string())?;
        }
        let font_size = 6.0 * unit;
        let box_width = (caption.chars().count() as f64 * font_size * 0.55) as i32 + 12;
        root.draw(&Rectangle::new(
            [(0, 0), (box_width, (font_size * 1.5) as i32)],
            WHITE.mix(0.8).filled(),
        ))
        .map_err(|e| e.to_string())?;
        root.draw(&Text::new(
            caption.to_string(),
            (6, (font_size * 0.2) as i32),
            (FONT, font_size).into_font().color(&BLACK),
        ))
        .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(rgb)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_camera_scene_puts_the_frusta_at_the_start_and_goal_and_the_board_at_its_depth() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/scenarios/exp1-paper.toml");
        let scenario = Scenario::load(&path, &[]).expect("exp1-paper");
        let centres = [[1.0, 2.0, 3.0], [0.5, 0.5, 0.5]];
        let scene = CameraScene::new(&scenario, &centres);
        assert_eq!(scene.path, centres);
        let start: [f64; 3] = scenario.desired_from_start.translation.vector.into();
        assert_eq!(scene.start[0], start);
        assert_eq!(scene.goal[0], [0.0; 3]);
        // The goal frustum's rectangle lies ahead of it, on +z.
        let depth = FRUSTUM.0 * scenario.desired_depth;
        assert!(scene.goal[1..].iter().all(|c| (c[2] - depth).abs() < 1e-15));
        // The start frustum is the goal's moved by c*Mc at the start.
        for (s, g) in scene.start[1..].iter().zip(&scene.goal[1..]) {
            let moved =
                scenario.desired_from_start * nalgebra::Point3::from(nalgebra::Vector3::from(*g));
            for i in 0..3 {
                assert!((s[i] - moved[i]).abs() < 1e-12);
            }
        }
        // The board, fronto-parallel at d*, closed, spanning its points.
        assert_eq!(scene.board.len(), 5);
        assert_eq!(scene.board[0], scene.board[4]);
        assert!(scene
            .board
            .iter()
            .all(|c| (c[2] - scenario.desired_depth).abs() < 1e-15));
        let widest = scenario
            .board
            .points()
            .iter()
            .map(|p| p.p_board.x)
            .fold(f64::MIN, f64::max);
        assert!((scene.board[1][0] - widest).abs() < 1e-15);
    }
}
