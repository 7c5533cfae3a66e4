//! Pictures of a solved grid spec, like the paper's GridWorld figures: a
//! PNG heat map per node (Values on the map, walls black, region letters,
//! the optimal path), and the DVG as `.dot` (plus `.svg` when Graphviz's
//! `dot` is installed).

use std::path::{Path, PathBuf};

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use dvg_sim::grid::{Cell, State};

use super::policy::{rollout, Rollout};
use super::{GridProblem, Solution};
use crate::dvg::Dvg;

/// Why pictures could not be written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("cannot create `{0}`: {1}")]
    Io(PathBuf, std::io::Error),
    #[error("drawing `{0}` failed: {1}")]
    Draw(PathBuf, String),
    #[error("the DVG is too large for the executive's 16-bit tables")]
    TooLarge,
    #[error("the executive faulted while rolling out the path: {0:?}")]
    Fault(dvg_runtime::executive::Fault),
}

const CELL: u32 = 56;
const TITLE: u32 = 56;
const BAR: u32 = 90;
const FONT: &str = "sans-serif";

/// Diverging colours: −1 red, 0 white, +1 blue (as the paper's Value plots).
fn value_colour(v: f64) -> RGBColor {
    let t = v.clamp(-1.0, 1.0);
    let (end, k) = if t < 0.0 {
        ((215.0, 48.0, 39.0), -t)
    } else {
        ((49.0, 104.0, 176.0), t)
    };
    let mix = |a: f64| (255.0 + (a - 255.0) * k).round() as u8;
    RGBColor(mix(end.0), mix(end.1), mix(end.2))
}

/// Writes every picture into `dir`; returns the files written.
pub fn write_all(
    dir: &Path,
    dvg: &Dvg,
    problem: &GridProblem,
    sol: &Solution,
    start: Option<State>,
) -> Result<Vec<PathBuf>, PlotError> {
    std::fs::create_dir_all(dir).map_err(|e| PlotError::Io(dir.to_path_buf(), e))?;
    // Registering is idempotent; the font ships inside the binary.
    let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
    let path = match start {
        Some(s) => {
            let flat = dvg.lower().ok_or(PlotError::TooLarge)?;
            Some(rollout(dvg, &flat, problem, sol, s, 10_000).map_err(PlotError::Fault)?)
        }
        None => None,
    };
    let mut written = Vec::new();
    for n in &dvg.nodes {
        let file = dir.join(format!("{}.png", n.id));
        let title = format!(
            "{}{} {}: {}",
            n.id,
            if n.id == dvg.root { " (root)" } else { "" },
            n.kind.name(),
            dvg.arena.print(n.formula)
        );
        heat_map(
            &file,
            &title,
            problem,
            &sol.values[n.id.index()],
            path.as_ref(),
            Some(n.id.0 as u16),
        )?;
        written.push(file);
    }
    if let Some(r) = &path {
        let file = dir.join("path.png");
        let (row, col) = problem.world.position(r.states[0]);
        let robustness = r
            .robustness
            .map_or("no loop".to_string(), |x| format!("{x:.3}"));
        let title = format!(
            "V*[{}] and the composed policy's path from {row},{col} (robustness {robustness})",
            dvg.arena.print(dvg.formula)
        );
        heat_map(
            &file,
            &title,
            problem,
            &sol.values[dvg.root.index()],
            Some(r),
            None,
        )?;
        written.push(file);
    }
    let dot_file = dir.join("dvg.dot");
    std::fs::write(&dot_file, dvg.to_dot()).map_err(|e| PlotError::Io(dot_file.clone(), e))?;
    written.push(dot_file.clone());
    let svg_file = dir.join("dvg.svg");
    let rendered = std::process::Command::new("dot")
        .arg("-Tsvg")
        .arg(&dot_file)
        .arg("-o")
        .arg(&svg_file)
        .status();
    if rendered.is_ok_and(|s| s.success()) {
        written.push(svg_file);
    }
    Ok(written)
}

/// One heat map. With a path, steps acted in `highlight` (all steps when
/// `None`) are drawn bold, the rest thin.
fn heat_map(
    file: &Path,
    title: &str,
    problem: &GridProblem,
    values: &[f64],
    path: Option<&Rollout>,
    highlight: Option<u16>,
) -> Result<(), PlotError> {
    let draw_err = |e: &dyn std::fmt::Display| PlotError::Draw(file.to_path_buf(), e.to_string());
    let map = &problem.world.map;
    let (w, h) = (map.cols as u32 * CELL, map.rows as u32 * CELL);
    let title_w = 8 * title.chars().count().min(120) as u32 + 20;
    let size = ((w + BAR + 20).max(480).max(title_w), h + TITLE + 20);
    let root = BitMapBackend::new(file, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| draw_err(&e))?;
    let title_style = TextStyle::from((FONT, 15).into_font()).color(&BLACK);
    let shown: String = if title.chars().count() > 120 {
        title.chars().take(117).collect::<String>() + "..."
    } else {
        title.to_string()
    };
    root.draw(&Text::new(shown, (10, 18), title_style))
        .map_err(|e| draw_err(&e))?;
    let origin = (10i32, TITLE as i32);
    let centre = |r: usize, c: usize| {
        (
            origin.0 + (c as u32 * CELL + CELL / 2) as i32,
            origin.1 + (r as u32 * CELL + CELL / 2) as i32,
        )
    };
    let label = TextStyle::from((FONT, 12).into_font()).pos(Pos::new(HPos::Center, VPos::Center));
    let letter_style = TextStyle::from((FONT, 15).into_font()).pos(Pos::new(HPos::Left, VPos::Top));
    for r in 0..map.rows {
        for c in 0..map.cols {
            let x0 = origin.0 + (c as u32 * CELL) as i32;
            let y0 = origin.1 + (r as u32 * CELL) as i32;
            let rect = [(x0, y0), (x0 + CELL as i32, y0 + CELL as i32)];
            let (fill, text, letter) = match (map.cell(r, c), problem.world.state_at(r, c)) {
                (Cell::Free(letter), Some(s)) => {
                    let v = values[s as usize];
                    (value_colour(v), Some(format!("{v:.2}")), letter)
                }
                _ => (RGBColor(40, 40, 40), None, None),
            };
            root.draw(&Rectangle::new(rect, fill.filled()))
                .map_err(|e| draw_err(&e))?;
            root.draw(&Rectangle::new(
                rect,
                RGBColor(200, 200, 200).stroke_width(1),
            ))
            .map_err(|e| draw_err(&e))?;
            if let Some(t) = text {
                let (cx, cy) = centre(r, c);
                root.draw(&Text::new(t, (cx, cy + CELL as i32 / 4), label.clone()))
                    .map_err(|e| draw_err(&e))?;
            }
            if let Some(l) = letter {
                root.draw(&Text::new(
                    l.to_string(),
                    (x0 + 4, y0 + 3),
                    letter_style.clone(),
                ))
                .map_err(|e| draw_err(&e))?;
            }
        }
    }
    if let Some(p) = path {
        for t in 0..p.states.len() {
            let a = p.states[t];
            let b = p
                .states
                .get(t + 1)
                .copied()
                .or(p.loop_start.map(|l| p.states[l]));
            let Some(b) = b else { continue };
            let bold = highlight.is_none() || p.nodes[t] == highlight;
            let (pa, pb) = (problem.world.position(a), problem.world.position(b));
            let style = if bold {
                RGBAColor(20, 20, 20, 0.7).stroke_width(4)
            } else {
                RGBAColor(90, 90, 90, 0.5).stroke_width(2)
            };
            root.draw(&PathElement::new(
                vec![centre(pa.0, pa.1), centre(pb.0, pb.1)],
                style,
            ))
            .map_err(|e| draw_err(&e))?;
        }
        let (r0, c0) = problem.world.position(p.states[0]);
        root.draw(&Circle::new(
            centre(r0, c0),
            7,
            RGBColor(20, 20, 20).filled(),
        ))
        .map_err(|e| draw_err(&e))?;
    }
    // Colour bar, −1 at the bottom to +1 at the top.
    let bx = origin.0 + w as i32 + 20;
    let steps = 40;
    let bar_h = h.max(120) as i32;
    for k in 0..steps {
        let v = 1.0 - 2.0 * (k as f64 + 0.5) / steps as f64;
        let y0 = origin.1 + bar_h * k / steps;
        let y1 = origin.1 + bar_h * (k + 1) / steps;
        root.draw(&Rectangle::new(
            [(bx, y0), (bx + 18, y1)],
            value_colour(v).filled(),
        ))
        .map_err(|e| draw_err(&e))?;
    }
    let tick = TextStyle::from((FONT, 12).into_font()).pos(Pos::new(HPos::Left, VPos::Center));
    for (v, y) in [
        (1.0, origin.1),
        (0.0, origin.1 + bar_h / 2),
        (-1.0, origin.1 + bar_h),
    ] {
        root.draw(&Text::new(format!("{v:+.0}"), (bx + 24, y), tick.clone()))
            .map_err(|e| draw_err(&e))?;
    }
    root.present().map_err(|e| draw_err(&e))?;
    Ok(())
}
