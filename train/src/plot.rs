//! Pictures of training: the curve (evaluation success rate and mean value
//! loss against environment steps) and an evaluation's robustness
//! histogram, as PNG with the embedded font.

use std::path::Path;

use plotters::prelude::*;

use super::eval::EvalReport;
use super::{Algo, CurvePoint};
use dvg_sim::env::Env;
use dvg_sim::variant::Variant;
use dvgc::gen::Family;
use dvgc::solve::plot::PlotError;

const FONT: &str = "sans-serif";

fn err(path: &Path, e: impl std::fmt::Display) -> PlotError {
    PlotError::Draw(path.to_path_buf(), e.to_string())
}

/// Draws a chart's legend in the figures' one style.
fn legend<'a, DB: DrawingBackend + 'a, X: Ranged, Y: Ranged>(
    c: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    path: &Path,
) -> Result<(), PlotError> {
    c.configure_series_labels()
        .label_font((FONT, 14))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(path, e))
}

/// Writes the training curve to `path`.
pub fn curve(path: &Path, title: &str, points: &[CurvePoint]) -> Result<(), PlotError> {
    let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
    let root = BitMapBackend::new(path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let (top, bottom) = root.split_vertically(350);
    let max_steps = points.last().map_or(1, |p| p.env_steps.max(1)) as f64 / 1e6;
    let mut c = ChartBuilder::on(&top)
        .caption(format!("{title}: success rate"), (FONT, 22))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..max_steps, 0.0..1.0)
        .map_err(|e| err(path, e))?;
    c.configure_mesh()
        .x_desc("environment steps (millions)")
        .label_style((FONT, 14))
        .draw()
        .map_err(|e| err(path, e))?;
    let succ: Vec<(f64, f64)> = points
        .iter()
        .filter_map(|p| p.success_rate.map(|s| (p.env_steps as f64 / 1e6, s)))
        .collect();
    c.draw_series(LineSeries::new(succ.clone(), BLUE.stroke_width(2)))
        .map_err(|e| err(path, e))?;
    c.draw_series(succ.iter().map(|&p| Circle::new(p, 4, BLUE.filled())))
        .map_err(|e| err(path, e))?;
    let max_loss = points
        .iter()
        .map(|p| p.value_loss)
        .fold(1e-6, f64::max)
        .min(10.0);
    let mut c = ChartBuilder::on(&bottom)
        .caption("mean value loss and crash rate", (FONT, 22))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..max_steps, 0.0..max_loss.max(0.01) * 1.05)
        .map_err(|e| err(path, e))?;
    c.configure_mesh()
        .x_desc("environment steps (millions)")
        .label_style((FONT, 14))
        .draw()
        .map_err(|e| err(path, e))?;
    c.draw_series(LineSeries::new(
        points
            .iter()
            .map(|p| (p.env_steps as f64 / 1e6, p.value_loss.min(max_loss))),
        RED.stroke_width(2),
    ))
    .map_err(|e| err(path, e))?
    .label("value loss")
    .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], RED));
    c.draw_series(LineSeries::new(
        points
            .iter()
            .map(|p| (p.env_steps as f64 / 1e6, p.crash_rate * max_loss)),
        BLACK.stroke_width(1),
    ))
    .map_err(|e| err(path, e))?
    .label("crash rate (scaled to the axis)")
    .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK));
    legend(&mut c, path)?;
    root.present().map_err(|e| err(path, e))?;
    Ok(())
}

/// With `difficulty_shares`: writes the environments each DVG node
/// trained on against environment steps to `path`, one row a node (node
/// 0 at the bottom), darker for more; `false` (nothing written) when the
/// curve has no shares.
pub fn shares(path: &Path, title: &str, points: &[CurvePoint]) -> Result<bool, PlotError> {
    let rows: Vec<&CurvePoint> = points
        .iter()
        .filter(|p| !p.envs_per_node.is_empty())
        .collect();
    let Some(first) = rows.first() else {
        return Ok(false);
    };
    let nodes = first.envs_per_node.len();
    let most = rows
        .iter()
        .flat_map(|p| p.envs_per_node.iter().copied())
        .max()
        .unwrap_or(1)
        .max(1);
    let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
    let root = BitMapBackend::new(path, (1000, 120 + 24 * nodes as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let max_steps = rows.last().map_or(1, |p| p.env_steps.max(1)) as f64 / 1e6;
    let mut c = ChartBuilder::on(&root)
        .caption(
            format!("{title}: environments per node (darkest: {most})"),
            (FONT, 20),
        )
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..max_steps, 0.0..nodes as f64)
        .map_err(|e| err(path, e))?;
    c.configure_mesh()
        .x_desc("environment steps (millions)")
        .y_desc("node (row n spans n to n + 1)")
        .y_labels(nodes.min(20))
        .y_label_formatter(&|y| format!("{}", y.round() as usize))
        .disable_x_mesh()
        .disable_y_mesh()
        .label_style((FONT, 14))
        .draw()
        .map_err(|e| err(path, e))?;
    // At most 500 columns: every `stride`-th iteration.
    let stride = rows.len().div_ceil(500).max(1);
    let mut cells = Vec::new();
    let mut x0 = 0.0;
    for p in rows.iter().step_by(stride) {
        let x1 = p.env_steps as f64 / 1e6;
        for (n, &count) in p.envs_per_node.iter().enumerate() {
            let shade = 1.0 - count as f64 / most as f64;
            let colour = RGBColor(
                (20.0 + 235.0 * shade) as u8,
                (60.0 + 195.0 * shade) as u8,
                (160.0 + 95.0 * shade) as u8,
            );
            cells.push(Rectangle::new(
                [(x0, n as f64), (x1, n as f64 + 1.0)],
                colour.filled(),
            ));
        }
        x0 = x1;
    }
    c.draw_series(cells).map_err(|e| err(path, e))?;
    root.present().map_err(|e| err(path, e))?;
    Ok(true)
}

/// Writes the robustness histogram of an evaluation to `path`.
pub fn histogram(path: &Path, title: &str, r: &EvalReport) -> Result<(), PlotError> {
    let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
    let root = BitMapBackend::new(path, (800, 450)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let top = r.tallest_bin();
    let mut c = ChartBuilder::on(&root)
        .caption(
            format!(
                "{title}: robustness, success {:.1} %",
                100.0 * r.success_rate
            ),
            (FONT, 22),
        )
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(45)
        .build_cartesian_2d(-1.0..1.0, 0..top + 1)
        .map_err(|e| err(path, e))?;
    c.configure_mesh()
        .x_desc("finite-trace robustness of the spec")
        .y_desc("episodes")
        .label_style((FONT, 14))
        .draw()
        .map_err(|e| err(path, e))?;
    c.draw_series(r.histogram.iter().map(|b| {
        let colour = if b.lo >= 0.0 { BLUE } else { RED };
        Rectangle::new([(b.lo, 0), (b.hi, b.count)], colour.mix(0.7).filled())
    }))
    .map_err(|e| err(path, e))?;
    root.present().map_err(|e| err(path, e))?;
    Ok(())
}

/// One recorded ablation run, as the figure needs it (a benchmark
/// record's other fields are ignored).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize)]
pub struct AblationRun {
    pub family: Family,
    pub n: usize,
    pub algo: Algo,
    pub success_rate: f64,
}

/// The learners the ablation figures draw, with their colours.
const METHODS: [(Algo, &str, RGBColor); 5] = [
    (Algo::Vdppo, "VDPPO", BLUE),
    (Algo::Ppo, "PPO", RED),
    (Algo::PpoLstm, "PPO-LSTM", RGBColor(230, 130, 0)),
    (Algo::Lcrl, "LCRL", RGBColor(0, 150, 60)),
    (Algo::Mppi, "TL-MPPI", RGBColor(130, 60, 170)),
];

/// The paper's ablation figure from recorded benchmark runs: success
/// against N, a panel per family (breadth and depth, and agents when
/// there are agents runs), a line per learner through the means over
/// seeds, the band between the seeds' lowest and highest, a dot per run.
pub fn ablation(path: &Path, runs: &[AblationRun]) -> Result<(), PlotError> {
    let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
    let mut families = vec![(Family::Breadth, "breadth"), (Family::Depth, "depth")];
    if runs.iter().any(|r| r.family == Family::Agents) {
        families.push((Family::Agents, "agents"));
    }
    let width = 550 * families.len() as u32;
    let root = BitMapBackend::new(path, (width, 450)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let panels = root.split_evenly((1, families.len()));
    for (area, (family, name)) in panels.iter().zip(families) {
        // Depth 1 is breadth 1's formula, so breadth 1's runs are drawn in
        // both panels.
        let in_panel = |r: &AblationRun| {
            r.family == family
                || (family == Family::Depth && r.family == Family::Breadth && r.n == 1)
        };
        let max_n = runs
            .iter()
            .filter(|r| r.family == family)
            .map(|r| r.n as f64)
            .fold(1.0, f64::max);
        let mut c = ChartBuilder::on(area)
            .caption(
                format!("{name}: success at the same step budget"),
                (FONT, 20),
            )
            .margin(12)
            .x_label_area_size(35)
            .y_label_area_size(45)
            .build_cartesian_2d(0.5..max_n + 0.5, 0.0..1.05)
            .map_err(|e| err(path, e))?;
        c.configure_mesh()
            .x_desc("N")
            .y_desc("success rate")
            .label_style((FONT, 14))
            .draw()
            .map_err(|e| err(path, e))?;
        for (algo, label, colour) in METHODS {
            let pts: Vec<(f64, f64)> = runs
                .iter()
                .filter(|r| in_panel(r) && r.algo == algo)
                .map(|r| (r.n as f64, r.success_rate))
                .collect();
            if pts.is_empty() {
                continue;
            }
            let mut ns: Vec<f64> = pts.iter().map(|p| p.0).collect();
            ns.sort_by(f64::total_cmp);
            ns.dedup();
            // Per N: mean, lowest and highest over the seeds.
            let spread: Vec<(f64, f64, f64, f64)> = ns
                .iter()
                .map(|&n| {
                    let v: Vec<f64> = pts.iter().filter(|p| p.0 == n).map(|p| p.1).collect();
                    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
                    let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    (n, v.iter().sum::<f64>() / v.len() as f64, lo, hi)
                })
                .collect();
            let band: Vec<(f64, f64)> = spread
                .iter()
                .map(|s| (s.0, s.3))
                .chain(spread.iter().rev().map(|s| (s.0, s.2)))
                .collect();
            c.draw_series(std::iter::once(Polygon::new(
                band,
                colour.mix(0.15).filled(),
            )))
            .map_err(|e| err(path, e))?;
            let means: Vec<(f64, f64)> = spread.iter().map(|s| (s.0, s.1)).collect();
            c.draw_series(LineSeries::new(means, colour.stroke_width(2)))
                .map_err(|e| err(path, e))?
                .label(label)
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour));
            c.draw_series(pts.iter().map(|&p| Circle::new(p, 4, colour.filled())))
                .map_err(|e| err(path, e))?;
        }
        legend(&mut c, path)?;
    }
    root.present().map_err(|e| err(path, e))?;
    Ok(())
}

/// One recorded run's learning curve, as the curves figure needs it.
#[derive(Clone, Debug, PartialEq)]
pub struct CurveRun {
    pub n: usize,
    pub seed: u64,
    /// `(env steps, validated success)` at each periodic validation.
    pub validation: Vec<(u64, f64)>,
    /// The kept checkpoint's success on the final evaluation.
    pub kept: f64,
}

/// Learning curves of one family, one panel per N (up to three in a
/// row): validated success against environment steps, a line per seed,
/// and the kept checkpoint's final-evaluation success as a dot at the
/// run's end. Runs whose kept dot sits far above the line's end were
/// kept on a lucky validation.
pub fn learning_curves(path: &Path, title: &str, runs: &[CurveRun]) -> Result<(), PlotError> {
    let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
    let mut ns: Vec<usize> = runs.iter().map(|r| r.n).collect();
    ns.sort_unstable();
    ns.dedup();
    let cols = ns.len().clamp(1, 3);
    let rows = ns.len().div_ceil(cols).max(1);
    // Wide enough for the title whatever the number of panels.
    let width = (420 * cols as u32).max(1000);
    let root = BitMapBackend::new(path, (width, 330 * rows as u32 + 40)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let root = root.titled(title, (FONT, 18)).map_err(|e| err(path, e))?;
    let palette = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK];
    for (panel, &n) in root.split_evenly((rows, cols)).iter().zip(&ns) {
        let mut mine: Vec<&CurveRun> = runs.iter().filter(|r| r.n == n).collect();
        mine.sort_by_key(|r| r.seed);
        let max_steps = mine
            .iter()
            .flat_map(|r| r.validation.iter().map(|v| v.0))
            .max()
            .unwrap_or(1)
            .max(1) as f64
            / 1e6;
        let mut c = ChartBuilder::on(panel)
            .caption(format!("N = {n}"), (FONT, 18))
            .margin(10)
            .x_label_area_size(32)
            .y_label_area_size(42)
            .build_cartesian_2d(0.0..max_steps * 1.02, 0.0..1.05)
            .map_err(|e| err(path, e))?;
        c.configure_mesh()
            .x_desc("env steps (M)")
            .y_desc("validated success")
            .label_style((FONT, 13))
            .draw()
            .map_err(|e| err(path, e))?;
        for (k, r) in mine.iter().enumerate() {
            let colour = palette[k % palette.len()];
            let pts: Vec<(f64, f64)> = r
                .validation
                .iter()
                .map(|&(t, s)| (t as f64 / 1e6, s))
                .collect();
            c.draw_series(LineSeries::new(pts.clone(), colour.stroke_width(2)))
                .map_err(|e| err(path, e))?
                .label(format!("seed {}", r.seed))
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour));
            if let Some(&(t, _)) = pts.last() {
                c.draw_series([Circle::new((t, r.kept), 5, colour.filled())])
                    .map_err(|e| err(path, e))?;
            }
        }
        legend(&mut c, path)?;
    }
    root.present().map_err(|e| err(path, e))?;
    Ok(())
}

/// One recorded team-task run, as the tasks figure needs it.
#[derive(Clone, Debug, PartialEq)]
pub struct TaskRun {
    pub task: String,
    /// The bar it belongs to: "VDPPO", "VDPPO int8" or "PPO".
    pub label: String,
    pub success_rate: f64,
}

/// Success per task at the recorded budgets: a bar per method at the
/// mean over seeds, a dot per seed.
pub fn tasks(path: &Path, title: &str, runs: &[TaskRun]) -> Result<(), PlotError> {
    let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
    let mut names: Vec<&str> = Vec::new();
    for r in runs {
        if !names.contains(&r.task.as_str()) {
            names.push(&r.task);
        }
    }
    let methods = [
        ("VDPPO", BLUE),
        ("VDPPO int8", RGBColor(120, 170, 240)),
        ("PPO", RED),
    ];
    let width = (160 * names.len().max(1) + 120) as u32;
    let root = BitMapBackend::new(path, (width, 480)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let mut c = ChartBuilder::on(&root)
        .caption(title, (FONT, 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(45)
        .build_cartesian_2d(0.0..names.len() as f64, 0.0..1.05)
        .map_err(|e| err(path, e))?;
    let labels = names.clone();
    c.configure_mesh()
        .disable_x_mesh()
        .x_labels(names.len() * 2 + 1)
        .x_label_formatter(&move |x| {
            let k = x.floor() as usize;
            if (x - x.floor() - 0.5).abs() < 0.01 && k < labels.len() {
                labels[k].to_string()
            } else {
                String::new()
            }
        })
        .y_desc("success rate")
        .label_style((FONT, 14))
        .draw()
        .map_err(|e| err(path, e))?;
    for (m, (label, colour)) in methods.iter().enumerate() {
        let mut first = true;
        for (k, name) in names.iter().enumerate() {
            let v: Vec<f64> = runs
                .iter()
                .filter(|r| r.task == *name && r.label == *label)
                .map(|r| r.success_rate)
                .collect();
            if v.is_empty() {
                continue;
            }
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            let x0 = k as f64 + 0.12 + 0.26 * m as f64;
            let bar = c
                .draw_series([Rectangle::new(
                    [(x0, 0.0), (x0 + 0.22, mean)],
                    colour.filled(),
                )])
                .map_err(|e| err(path, e))?;
            if first {
                let colour = *colour;
                bar.label(*label).legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 15, y + 5)], colour.filled())
                });
                first = false;
            }
            c.draw_series(
                v.iter()
                    .map(|&s| Circle::new((x0 + 0.11, s), 4, BLACK.filled())),
            )
            .map_err(|e| err(path, e))?;
        }
    }
    legend(&mut c, path)?;
    root.present().map_err(|e| err(path, e))?;
    Ok(())
}

/// What a panel of paths shows besides the paths.
enum Scenery {
    /// Boxes (grey), targets (numbered, fixed).
    DoubleInt {
        boxes: Vec<[(f64, f64); 2]>,
        centres: Vec<[f32; 2]>,
    },
    /// Boxes, the drones' no-fly zone (pink), targets where they were.
    Delivery {
        boxes: Vec<[(f64, f64); 2]>,
        no_fly: Option<[(f64, f64); 2]>,
    },
    /// The wall (black), the gates (numbered) and the pen.
    Herding { walls: Vec<[(f64, f64); 2]> },
}

impl Scenery {
    fn of(env: &Env) -> Self {
        match env {
            Env::DoubleInt(d) => Scenery::DoubleInt {
                boxes: box_corners(),
                centres: d.centres.clone(),
            },
            Env::Delivery(d) => {
                use dvg_sim::delivery::{GROUND_BOXES, NO_FLY};
                let square = |c: [f32; 2], h: f32| {
                    let (cx, cy, h) = (f64::from(c[0]), f64::from(c[1]), f64::from(h));
                    [(cx - h, cy - h), (cx + h, cy + h)]
                };
                match d.variant {
                    Variant::Sim => Scenery::Delivery {
                        boxes: box_corners(),
                        no_fly: None,
                    },
                    Variant::Hardware => Scenery::Delivery {
                        boxes: GROUND_BOXES.iter().map(|&(c, h)| square(c, h)).collect(),
                        no_fly: Some(square(NO_FLY.0, NO_FLY.1)),
                    },
                }
            }
            Env::Herding(h) => Scenery::Herding {
                walls: h
                    .walls()
                    .iter()
                    .map(|r| {
                        let f = |p: [f32; 2]| (f64::from(p[0]), f64::from(p[1]));
                        [f(r.lo), f(r.hi)]
                    })
                    .collect(),
            },
        }
    }

    /// Whether one episode is drawn per panel (team tasks: agents and the
    /// moving things would hide each other over many episodes).
    fn one_per_panel(&self) -> bool {
        !matches!(self, Scenery::DoubleInt { .. })
    }
}

/// Draws evaluation paths over the task's arena, each agent's segments
/// coloured by the node the executive acted in; a black dot marks each
/// start, a black cross where a path ended in a terminating event. The
/// double integrator: the first `count` paths in one panel, boxes grey,
/// targets numbered. Team tasks: the first four episodes in four panels,
/// with Herding's sheep (brown, their end a disc of their size), wall,
/// gates and pen, or Delivery's targets at every place they jumped to
/// (green, numbered by drone) and the hardware layout's no-fly zone.
pub fn paths(
    path: &Path,
    title: &str,
    r: &EvalReport,
    env: &Env,
    count: usize,
) -> Result<(), PlotError> {
    let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
    let scenery = Scenery::of(env);
    let shown = if scenery.one_per_panel() {
        r.paths.len().min(4)
    } else {
        r.paths.len().min(count)
    };
    let ok = r
        .paths
        .iter()
        .take(shown)
        .filter(|p| p.robustness > 0.0)
        .count();
    let size = if scenery.one_per_panel() {
        (1200, 1240)
    } else {
        (800, 840)
    };
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let root = root
        .titled(
            &format!("{title}: {shown} evaluation paths, {ok} satisfy the spec"),
            (FONT, 20),
        )
        .map_err(|e| err(path, e))?;
    if scenery.one_per_panel() {
        for (k, panel) in root.split_evenly((2, 2)).iter().enumerate().take(shown) {
            let p = &r.paths[k];
            let caption = format!("episode {k}: robustness {:+.2}", p.robustness);
            draw_panel(
                panel,
                path,
                &caption,
                &scenery,
                std::slice::from_ref(p),
                r.horizon,
            )?;
        }
    } else {
        draw_panel(&root, path, "", &scenery, &r.paths[..shown], r.horizon)?;
    }
    root.present().map_err(|e| err(path, e))?;
    Ok(())
}

/// One panel of [`paths`].
fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    path: &Path,
    caption: &str,
    scenery: &Scenery,
    episodes: &[super::eval::Path],
    horizon: usize,
) -> Result<(), PlotError> {
    use dvg_sim::double_int::ARENA;
    let a = f64::from(ARENA);
    let mut c = ChartBuilder::on(area)
        .caption(caption, (FONT, 16))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(35)
        .build_cartesian_2d(-a..a, -a..a)
        .map_err(|e| err(path, e))?;
    c.configure_mesh()
        .label_style((FONT, 13))
        .disable_mesh()
        .draw()
        .map_err(|e| err(path, e))?;
    // Metres to pixels (the plot is square).
    let scale = f64::from(c.backend_coord(&(a, 0.0)).0 - c.backend_coord(&(0.0, 0.0)).0) / a;
    let px = |m: f32| (f64::from(m) * scale).round().max(3.0) as i32;
    let grey = RGBColor(150, 150, 150);
    let green = RGBColor(40, 160, 60);
    let circle = |c: &mut ChartContext<DB, _>,
                  at: [f32; 2],
                  radius: f32,
                  colour: RGBAColor,
                  label: String| {
        let p = (f64::from(at[0]), f64::from(at[1]));
        c.draw_series([Circle::new(p, px(radius), colour.filled())])
            .map_err(|e| err(path, e))?;
        c.draw_series([Text::new(label, (p.0 + 0.15, p.1 + 0.15), (FONT, 15))])
            .map_err(|e| err(path, e))
            .map(|_| ())
    };
    match scenery {
        Scenery::DoubleInt { boxes, centres } => {
            c.draw_series(boxes.iter().map(|b| Rectangle::new(*b, grey.filled())))
                .map_err(|e| err(path, e))?;
            for (j, t) in centres.iter().enumerate() {
                let r = dvg_sim::double_int::TARGET_REACH;
                circle(&mut c, *t, r, green.mix(0.5), format!("{j}"))?;
            }
        }
        Scenery::Delivery { boxes, no_fly } => {
            if let Some(b) = no_fly {
                c.draw_series([Rectangle::new(
                    *b,
                    RGBColor(240, 170, 190).mix(0.5).filled(),
                )])
                .map_err(|e| err(path, e))?;
            }
            c.draw_series(boxes.iter().map(|b| Rectangle::new(*b, grey.filled())))
                .map_err(|e| err(path, e))?;
            for p in episodes {
                let mut seen: Vec<[f32; 2]> = Vec::new();
                for step in &p.others {
                    for (d, t) in step.iter().enumerate() {
                        if !seen.contains(t) {
                            seen.push(*t);
                            circle(&mut c, *t, 0.5, green.mix(0.35), format!("{d}"))?;
                        }
                    }
                }
            }
        }
        Scenery::Herding { walls } => {
            use dvg_sim::herding::{CIRCLE, GATES, PEN};
            for (j, g) in GATES.iter().enumerate() {
                circle(&mut c, *g, CIRCLE, grey.mix(0.25), format!("gate {j}"))?;
            }
            circle(
                &mut c,
                PEN,
                CIRCLE,
                RGBColor(255, 160, 60).mix(0.3),
                "pen".into(),
            )?;
            c.draw_series(walls.iter().map(|b| Rectangle::new(*b, BLACK.filled())))
                .map_err(|e| err(path, e))?;
            let brown = RGBColor(140, 86, 75);
            for p in episodes {
                let sheep = p.others.first().map_or(0, |v| v.len());
                for k in 0..sheep {
                    let pts: Vec<(f64, f64)> = p
                        .others
                        .iter()
                        .map(|v| (f64::from(v[k][0]), f64::from(v[k][1])))
                        .collect();
                    c.draw_series([PathElement::new(pts.clone(), brown.stroke_width(2))])
                        .map_err(|e| err(path, e))?;
                    if let (Some(&s), Some(&e)) = (pts.first(), pts.last()) {
                        c.draw_series([Circle::new(s, 4, brown.filled())])
                            .map_err(|e| err(path, e))?;
                        let r = px(dvg_sim::herding::RADIUS);
                        c.draw_series([Circle::new(e, r, brown.mix(0.5).filled())])
                            .map_err(|e| err(path, e))?;
                    }
                }
            }
        }
    }
    let palette = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(148, 103, 189),
        RGBColor(214, 39, 40),
        RGBColor(23, 190, 207),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(188, 189, 34),
    ];
    for p in episodes {
        let agents = p.positions.first().map_or(0, |v| v.len());
        for i in 0..agents {
            let pts: Vec<(f64, f64)> = p
                .positions
                .iter()
                .map(|v| (f64::from(v[i][0]), f64::from(v[i][1])))
                .collect();
            for (k, w) in pts.windows(2).enumerate() {
                let node = p.nodes.get(k).copied().flatten();
                let colour = node.map_or(BLACK, |n| palette[usize::from(n) % palette.len()]);
                c.draw_series([PathElement::new(vec![w[0], w[1]], colour.stroke_width(2))])
                    .map_err(|e| err(path, e))?;
            }
            if let Some(&s) = pts.first() {
                c.draw_series([Circle::new(s, 4, BLACK.filled())])
                    .map_err(|e| err(path, e))?;
                c.draw_series([Text::new(
                    format!("{i}"),
                    (s.0 + 0.12, s.1 - 0.12),
                    (FONT, 14),
                )])
                .map_err(|e| err(path, e))?;
            }
            let crashed = p.positions.len() <= horizon;
            if let (true, Some(&e)) = (crashed, pts.last()) {
                c.draw_series([Cross::new(e, 7, BLACK.stroke_width(3))])
                    .map_err(|e| err(path, e))?;
            }
        }
    }
    Ok(())
}

/// Corners of the double integrator's boxes where an agent's centre is
/// inside (the authors' test: half-extents (r − radius)·r·lw and
/// (r − radius)·r).
fn box_corners() -> Vec<[(f64, f64); 2]> {
    use dvg_sim::double_int::{OBSTACLES, RADIUS};
    OBSTACLES
        .iter()
        .map(|o| {
            let (hx, hy) = (
                f64::from((o.r - RADIUS) * o.r * o.lw),
                f64::from((o.r - RADIUS) * o.r),
            );
            let (cx, cy) = (f64::from(o.centre[0]), f64::from(o.centre[1]));
            [(cx - hx, cy - hy), (cx + hx, cy + hy)]
        })
        .collect()
}

/// A panel per node (up to 16) of its critic's Value at rest over the
/// arena: blue +1, white 0, red −1, with the boxes outlined and the
/// targets marked.
pub fn values(
    path: &Path,
    title: &str,
    maps: &[super::eval::ValueMap],
    centres: &[[f32; 2]],
) -> Result<(), PlotError> {
    use dvg_sim::double_int::ARENA;
    let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
    let shown = maps.len().min(16);
    let cols = (1..=4).find(|c| c * c >= shown).unwrap_or(4);
    let rows = shown.div_ceil(cols).max(1);
    let side = 320u32;
    let root =
        BitMapBackend::new(path, (side * cols as u32, side * rows as u32 + 40)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let (head, body) = root.split_vertically(40);
    let more = if maps.len() > shown {
        format!(" (first {shown} of {} nodes)", maps.len())
    } else {
        String::new()
    };
    head.titled(&format!("{title}: critic Value at rest{more}"), (FONT, 20))
        .map_err(|e| err(path, e))?;
    let a = f64::from(ARENA);
    for (panel, m) in body.split_evenly((rows, cols)).iter().zip(maps) {
        let mut c = ChartBuilder::on(panel)
            .caption(&m.label, (FONT, 12))
            .margin(6)
            .build_cartesian_2d(-a..a, -a..a)
            .map_err(|e| err(path, e))?;
        let cell = 2.0 * a / m.res as f64;
        c.draw_series(m.values.iter().enumerate().map(|(k, &v)| {
            let (i, j) = ((k % m.res) as f64, (k / m.res) as f64);
            let (x0, y0) = (-a + i * cell, a - j * cell);
            let t = f64::from(v.clamp(-1.0, 1.0));
            let colour = if t >= 0.0 {
                RGBColor(
                    (255.0 * (1.0 - t)) as u8,
                    (255.0 * (1.0 - 0.6 * t)) as u8,
                    255,
                )
            } else {
                RGBColor(
                    255,
                    (255.0 * (1.0 + 0.8 * t)) as u8,
                    (255.0 * (1.0 + t)) as u8,
                )
            };
            Rectangle::new([(x0, y0), (x0 + cell, y0 - cell)], colour.filled())
        }))
        .map_err(|e| err(path, e))?;
        c.draw_series(
            box_corners()
                .into_iter()
                .map(|b| Rectangle::new(b, BLACK.stroke_width(1))),
        )
        .map_err(|e| err(path, e))?;
        for (j, t) in centres.iter().enumerate() {
            let p = (f64::from(t[0]), f64::from(t[1]));
            c.draw_series([Circle::new(p, 3, BLACK.filled())])
                .map_err(|e| err(path, e))?;
            c.draw_series([Text::new(
                format!("{j}"),
                (p.0 + 0.2, p.1 + 0.2),
                (FONT, 11),
            )])
            .map_err(|e| err(path, e))?;
        }
    }
    root.present().map_err(|e| err(path, e))?;
    Ok(())
}

/// One agent of a start drawn by [`starts`]: where it is, its velocity,
/// and whether it belongs to the group the start is doomed by.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StartAgent {
    pub position: [f32; 2],
    pub velocity: [f32; 2],
    pub culprit: bool,
}

/// One panel of [`starts`]: a caption and its starts.
#[derive(Clone, Debug, PartialEq)]
pub struct StartsPanel {
    pub caption: String,
    pub starts: Vec<Vec<StartAgent>>,
}

/// Double-integrator starts over the arena, a panel each (`cols` to a
/// row): the boxes grey, each agent a dot with a line showing where its
/// velocity takes it in one second, the agents a start is doomed by in
/// red and the others in grey, an outline at the arena's edge for
/// agents (4.8 m).
pub fn starts(
    path: &Path,
    title: &str,
    panels: &[StartsPanel],
    cols: usize,
) -> Result<(), PlotError> {
    use dvg_sim::double_int::{ARENA, RADIUS};
    let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
    let cols = cols.clamp(1, panels.len().max(1));
    let rows = panels.len().div_ceil(cols).max(1);
    let root =
        BitMapBackend::new(path, (360 * cols as u32, 380 * rows as u32 + 40)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let root = root.titled(title, (FONT, 18)).map_err(|e| err(path, e))?;
    let a = f64::from(ARENA);
    let edge = f64::from(ARENA - RADIUS);
    let grey = RGBColor(150, 150, 150);
    for (area, panel) in root.split_evenly((rows, cols)).iter().zip(panels) {
        let mut c = ChartBuilder::on(area)
            .caption(&panel.caption, (FONT, 15))
            .margin(8)
            .x_label_area_size(22)
            .y_label_area_size(28)
            .build_cartesian_2d(-a..a, -a..a)
            .map_err(|e| err(path, e))?;
        c.configure_mesh()
            .label_style((FONT, 11))
            .disable_mesh()
            .draw()
            .map_err(|e| err(path, e))?;
        c.draw_series(
            box_corners()
                .into_iter()
                .map(|b| Rectangle::new(b, grey.filled())),
        )
        .map_err(|e| err(path, e))?;
        c.draw_series([PathElement::new(
            vec![
                (-edge, -edge),
                (edge, -edge),
                (edge, edge),
                (-edge, edge),
                (-edge, -edge),
            ],
            BLACK.mix(0.4),
        )])
        .map_err(|e| err(path, e))?;
        for start in &panel.starts {
            for agent in start {
                let colour = if agent.culprit {
                    RED.to_rgba()
                } else {
                    grey.mix(0.8)
                };
                let p = (f64::from(agent.position[0]), f64::from(agent.position[1]));
                let to = (
                    p.0 + f64::from(agent.velocity[0]),
                    p.1 + f64::from(agent.velocity[1]),
                );
                c.draw_series([PathElement::new(vec![p, to], colour.stroke_width(2))])
                    .map_err(|e| err(path, e))?;
                c.draw_series([Circle::new(p, 4, colour.filled())])
                    .map_err(|e| err(path, e))?;
            }
        }
    }
    root.present().map_err(|e| err(path, e))?;
    Ok(())
}
