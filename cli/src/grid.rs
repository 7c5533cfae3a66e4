//! `dvgc solve` and `dvgc rollout`: a grid spec's exact DP Values (table,
//! JSON, pictures) and the composed policy rolled out on them.

use std::path::Path;

use miette::{IntoDiagnostic, Report, WrapErr};

use crate::read_source;
use dvgc::spec_to_dvg;

/// Parses, decomposes and solves a grid spec.
fn solved(
    file: &Path,
    gamma: f64,
) -> miette::Result<(dvgc::Dvg, dvgc::solve::GridProblem, dvgc::solve::Solution)> {
    let source = read_source(file)?;
    let (spec, dvg) = spec_to_dvg(&source).map_err(Report::new)?;
    let problem = dvgc::solve::GridProblem::from_spec(&spec)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot solve `{}`", file.display()))?;
    let sol = dvgc::solve::solve(&dvg, &problem, gamma).into_diagnostic()?;
    Ok((dvg, problem, sol))
}

fn start_state(problem: &dvgc::solve::GridProblem, (r, c): (usize, usize)) -> miette::Result<u32> {
    problem.world.state_at(r, c).ok_or_else(|| {
        miette::miette!(
            "{r},{c} is not a free cell of the map ({} rows, {} columns, counting from 0)",
            problem.world.map.rows,
            problem.world.map.cols
        )
    })
}

pub(crate) fn rollout(
    file: &Path,
    from: (usize, usize),
    steps: usize,
    gamma: f64,
) -> miette::Result<()> {
    let (dvg, problem, sol) = solved(file, gamma)?;
    let start = start_state(&problem, from)?;
    let flat = dvg
        .lower()
        .ok_or_else(|| miette::miette!("the DVG is too large for the runtime's 16-bit tables"))?;
    let r = dvgc::solve::policy::rollout(&dvg, &flat, &problem, &sol, start, steps)
        .map_err(|f| miette::miette!("the executive faulted: {f:?}"))?;
    println!(
        "{:>5}  {:>9}  {:<6}  {:<6}  node formula",
        "step", "cell", "node", "action"
    );
    for (t, &s) in r.states.iter().enumerate() {
        let (row, col) = problem.world.position(s);
        let node = r.nodes[t].map_or("done".to_string(), |n| format!("n{n}"));
        let formula = r.nodes[t].map_or(String::new(), |n| {
            dvg.arena.print(dvg.nodes[usize::from(n)].formula)
        });
        let action = dvg_sim::grid::ACTIONS[usize::from(r.actions[t])].name();
        let mark = if r.loop_start == Some(t) {
            "  <- loop starts"
        } else {
            ""
        };
        println!(
            "{t:>5}  {:>9}  {node:<6}  {action:<6}  {formula}{mark}",
            format!("{row},{col}")
        );
    }
    let v = sol.root_values(&dvg)[start as usize];
    match (r.loop_start, r.robustness) {
        (Some(l), Some(rho)) => println!(
            "the trajectory repeats from step {l} (period {}); robustness {rho} (V* = {v})",
            r.states.len() - l
        ),
        _ => println!("no loop within {steps} steps; V* = {v}"),
    }
    Ok(())
}

pub(crate) fn solve(
    file: &Path,
    gamma: f64,
    json: bool,
    plot: Option<&Path>,
    from: Option<(usize, usize)>,
) -> miette::Result<()> {
    // A path is drawn only with `--from` (the composed policy's).
    let (dvg, problem, sol) = solved(file, gamma)?;
    for n in &dvg.nodes {
        eprintln!(
            "{:>5} {:<16} {:>6} sweeps  {}",
            n.id.to_string(),
            n.kind.name(),
            sol.sweeps[n.id.index()],
            dvg.arena.print(n.formula)
        );
    }
    for (g, outer) in sol.outer_iterations.iter().enumerate() {
        eprintln!("loop group {g}: {outer} outer iterations");
    }
    if json {
        let doc = dvgc::solve::report::solution_json(&dvg, &problem, &sol);
        println!("{}", serde_json::to_string_pretty(&doc).into_diagnostic()?);
    } else {
        print!("{}", dvgc::solve::report::value_table(&dvg, &problem, &sol));
    }
    if let Some(dir) = plot {
        let start = match from {
            Some(cell) => Some(start_state(&problem, cell)?),
            None => None,
        };
        let written = dvgc::solve::plot::write_all(dir, &dvg, &problem, &sol, start)
            .into_diagnostic()
            .wrap_err_with(|| format!("cannot write plots to `{}`", dir.display()))?;
        for p in written {
            eprintln!("wrote {}", p.display());
        }
    }
    Ok(())
}
