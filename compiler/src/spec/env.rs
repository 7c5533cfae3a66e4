//! Environments a spec can name, their parameters, and the signals and
//! functions each declares for proposition expressions. Adding a simulator
//! means declaring its signals here; the type checker is generic over them.

use super::ast::{EnvBlock, Param, Value};
use super::diag::{ErrorKind, Reporter, Span, SpecError};

/// The shape of a signal or expression value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    Scalar,
    Vector(usize),
}

impl Shape {
    pub fn describe(self) -> String {
        match self {
            Shape::Scalar => "a scalar".into(),
            Shape::Vector(n) => format!("a {n}-vector"),
        }
    }
}

/// A named signal of the environment's state, e.g. `agent0.pos`.
#[derive(Clone, Debug)]
pub struct Signal {
    pub name: String,
    pub shape: Shape,
}

/// A function the environment adds to the built-ins, taking string
/// arguments from a fixed set (e.g. `region("a")` on a grid).
#[derive(Clone, Debug)]
pub struct EnvFunction {
    pub name: String,
    pub choices: Vec<String>,
    /// Where the choices come from, for error messages.
    pub choices_from: String,
}

/// What proposition expressions may refer to in this environment.
#[derive(Clone, Debug, Default)]
pub struct Schema {
    pub signals: Vec<Signal>,
    pub functions: Vec<EnvFunction>,
}

impl Schema {
    pub fn signal(&self, name: &str) -> Option<&Signal> {
        self.signals.iter().find(|s| s.name == name)
    }

    pub fn function(&self, name: &str) -> Option<&EnvFunction> {
        self.functions.iter().find(|f| f.name == name)
    }

    fn add(&mut self, name: impl Into<String>, shape: Shape) {
        self.signals.push(Signal {
            name: name.into(),
            shape,
        });
    }
}

pub use dvg_sim::grid::{Cell, GridMap};
pub use dvg_sim::variant::Variant;

/// Which simulator, with its parameters.
#[derive(Clone, Debug, PartialEq)]
pub enum EnvKind {
    Grid(GridMap),
    DoubleInt {
        agents: usize,
        targets: usize,
    },
    /// `relative`: the signals end with each herder's vector to each
    /// sheep.
    Herding {
        variant: Variant,
        relative: bool,
    },
    /// `relative`: the signals end with each drone's vectors to its
    /// target and to the truck; `clearance`: then with each agent's own
    /// dense obstacle predicate and direction away from the boxes;
    /// `separation`: then with each drone's vector to the other, each
    /// agent's dense edge predicate and the team's (`oob_dense`).
    Delivery {
        variant: Variant,
        relative: bool,
        clearance: bool,
        separation: bool,
    },
}

/// A checked `env` block.
#[derive(Clone, Debug)]
pub struct Env {
    pub name: String,
    pub kind: EnvKind,
    pub schema: Schema,
}

pub const ENV_NAMES: [&str; 4] = ["grid", "double_int", "herding", "delivery"];

/// Checks an `env` block and builds its schema.
pub fn build_env(block: &EnvBlock, rep: &Reporter) -> Result<Env, SpecError> {
    let params = Params { block, rep };
    let kind = match block.name.as_str() {
        "grid" => {
            params.only(&["map"])?;
            let (text, span) = params.string("map")?.ok_or_else(|| {
                rep.error(
                    ErrorKind::BadParameter,
                    block.span,
                    "`env grid` needs a `map`",
                    "no map",
                    Some("add `map = \"\"\" ... \"\"\"` with `#` walls, `.` free cells and letters for regions".into()),
                )
            })?;
            EnvKind::Grid(parse_map(text, span, rep)?)
        }
        "double_int" => {
            params.only(&["agents", "targets"])?;
            EnvKind::DoubleInt {
                agents: params.count("agents", 1, 1, dvg_sim::double_int::MAX_AGENTS)?,
                targets: params.count("targets", 10, 1, dvg_sim::double_int::MAX_TARGETS)?,
            }
        }
        "herding" => {
            params.only(&["variant", "relative"])?;
            EnvKind::Herding {
                variant: params.variant()?,
                relative: params.flag("relative")?,
            }
        }
        "delivery" => {
            params.only(&["variant", "relative", "clearance", "separation"])?;
            EnvKind::Delivery {
                variant: params.variant()?,
                relative: params.flag("relative")?,
                clearance: params.flag("clearance")?,
                separation: params.flag("separation")?,
            }
        }
        other => {
            return Err(rep.error(
                ErrorKind::UnknownEnv,
                block.name_span,
                format!("unknown environment `{other}`"),
                "no such environment",
                Some(format!(
                    "{}the environments are {}",
                    did_you_mean(other, ENV_NAMES.iter().copied())
                        .map(|s| format!("did you mean `{s}`? "))
                        .unwrap_or_default(),
                    ENV_NAMES.map(|n| format!("`{n}`")).join(", ")
                )),
            ))
        }
    };
    let schema = schema_of(&kind);
    Ok(Env {
        name: block.name.clone(),
        kind,
        schema,
    })
}

/// The signals and functions of an environment. The continuous ones come
/// from their simulators (`dvg_sim::double_int`, `herding`, `delivery`),
/// in the order each writes them.
fn schema_of(kind: &EnvKind) -> Schema {
    let mut s = Schema::default();
    match kind {
        EnvKind::Grid(map) => {
            s.add("cell", Shape::Vector(2));
            s.functions.push(EnvFunction {
                name: "region".into(),
                choices: map.regions().iter().map(|c| c.to_string()).collect(),
                choices_from: "the letters on the map".into(),
            });
        }
        EnvKind::DoubleInt { agents, targets } => add_signals(
            &mut s,
            dvg_sim::double_int::DoubleInt::signal_layout(*agents, *targets),
        ),
        EnvKind::Herding { variant, relative } => add_signals(
            &mut s,
            dvg_sim::herding::Herding::new(*variant)
                .with_relative(*relative)
                .signal_layout(),
        ),
        EnvKind::Delivery {
            variant,
            relative,
            clearance,
            separation,
        } => add_signals(
            &mut s,
            dvg_sim::delivery::Delivery::new(*variant)
                .with_relative(*relative)
                .with_clearance(*clearance)
                .with_separation(*separation)
                .signal_layout(),
        ),
    }
    s
}

fn add_signals(s: &mut Schema, signals: Vec<dvg_sim::double_int::Signal>) {
    for signal in signals {
        let shape = if signal.width == 1 {
            Shape::Scalar
        } else {
            Shape::Vector(signal.width)
        };
        s.add(signal.name, shape);
    }
}

struct Params<'a> {
    block: &'a EnvBlock,
    rep: &'a Reporter,
}

impl Params<'_> {
    fn get(&self, key: &str) -> Option<&Param> {
        self.block.params.iter().find(|p| p.key == key)
    }

    /// Rejects unknown and repeated keys.
    fn only(&self, allowed: &[&str]) -> Result<(), SpecError> {
        for (i, p) in self.block.params.iter().enumerate() {
            if !allowed.contains(&p.key.as_str()) {
                let help = if allowed.is_empty() {
                    format!("`env {}` takes no parameters", self.block.name)
                } else {
                    let suggestion = did_you_mean(&p.key, allowed.iter().copied())
                        .map(|s| format!("did you mean `{s}`? "))
                        .unwrap_or_default();
                    format!(
                        "{suggestion}`env {}` takes {}",
                        self.block.name,
                        allowed
                            .iter()
                            .map(|k| format!("`{k}`"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    )
                };
                return Err(self.rep.error(
                    ErrorKind::BadParameter,
                    p.key_span,
                    format!(
                        "unknown parameter `{}` for `env {}`",
                        p.key, self.block.name
                    ),
                    "unknown parameter",
                    Some(help),
                ));
            }
            if self.block.params[..i].iter().any(|q| q.key == p.key) {
                return Err(self.rep.error(
                    ErrorKind::BadParameter,
                    p.key_span,
                    format!("parameter `{}` is given twice", p.key),
                    "repeated",
                    Some("keep one of them".into()),
                ));
            }
        }
        Ok(())
    }

    fn string(&self, key: &str) -> Result<Option<(&str, Span)>, SpecError> {
        match self.get(key) {
            None => Ok(None),
            Some(Param {
                value: Value::Str(s),
                value_span,
                ..
            }) => Ok(Some((s.as_str(), *value_span))),
            Some(p) => Err(self.wrong_type(p, "a string")),
        }
    }

    /// The `variant` parameter: `"sim"` (the default) or `"hardware"`.
    fn variant(&self) -> Result<Variant, SpecError> {
        let Some((name, span)) = self.string("variant")? else {
            return Ok(Variant::Sim);
        };
        Variant::from_name(name).ok_or_else(|| {
            self.rep.error(
                ErrorKind::BadParameter,
                span,
                format!("unknown variant `{name}` for `env {}`", self.block.name),
                "no such variant",
                Some(format!(
                    "{}the variants are {}",
                    did_you_mean(name, Variant::NAMES.iter().copied())
                        .map(|s| format!("did you mean `{s}`? "))
                        .unwrap_or_default(),
                    Variant::NAMES.map(|n| format!("`\"{n}\"`")).join(", ")
                )),
            )
        })
    }

    /// A yes/no parameter, `true` or `false` (default false).
    fn flag(&self, key: &str) -> Result<bool, SpecError> {
        match self.get(key) {
            None => Ok(false),
            Some(p) => match &p.value {
                Value::Word(w) if w == "true" => Ok(true),
                Value::Word(w) if w == "false" => Ok(false),
                _ => Err(self.rep.error(
                    ErrorKind::BadParameter,
                    p.value_span,
                    format!("`{key}` must be `true` or `false`"),
                    "not true or false",
                    Some(format!("write `{key} = true`")),
                )),
            },
        }
    }

    fn count(&self, key: &str, default: usize, min: usize, max: usize) -> Result<usize, SpecError> {
        match self.get(key) {
            None => Ok(default),
            Some(p) => match p.value {
                Value::Num(n) if n.fract() == 0.0 && n >= min as f64 && n <= max as f64 => {
                    Ok(n as usize)
                }
                _ => Err(self.rep.error(
                    ErrorKind::BadParameter,
                    p.value_span,
                    format!("`{key}` must be a whole number from {min} to {max}"),
                    "out of range",
                    Some(format!("write e.g. `{key} = {default}`")),
                )),
            },
        }
    }

    fn wrong_type(&self, p: &Param, want: &str) -> SpecError {
        self.rep.error(
            ErrorKind::BadParameter,
            p.value_span,
            format!("`{}` must be {want}, not {}", p.key, p.value.describe()),
            "wrong type",
            None,
        )
    }
}

/// Parses a grid map: `#` walls, `.` free, letters regions.
fn parse_map(text: &str, span: Span, rep: &Reporter) -> Result<GridMap, SpecError> {
    let lines: Vec<&str> = text.lines().collect();
    let bad = |msg: String, help: &str| {
        rep.error(
            ErrorKind::BadMap,
            span,
            msg,
            "in this map",
            Some(help.to_string()),
        )
    };
    if lines.iter().all(|l| l.trim().is_empty()) {
        return Err(rep.error(
            ErrorKind::EmptyMap,
            span,
            "the grid map is empty",
            "no cells",
            Some("draw the map with `#` walls, `.` free cells and letters for regions".into()),
        ));
    }
    let cols = lines.iter().map(|l| l.chars().count()).max().unwrap_or(0);
    let mut cells = Vec::with_capacity(lines.len() * cols);
    for (r, line) in lines.iter().enumerate() {
        let n = line.chars().count();
        if n != cols {
            return Err(bad(
                format!("map row {r} has {n} cells, other rows have {cols}"),
                "give every row the same width (pad with `#`)",
            ));
        }
        for (c, ch) in line.chars().enumerate() {
            cells.push(match ch {
                '#' => Cell::Wall,
                '.' => Cell::Free(None),
                l if l.is_ascii_alphabetic() => Cell::Free(Some(l)),
                other => {
                    return Err(bad(
                        format!(
                            "map cell at row {r}, column {c} is `{}`",
                            other.escape_default()
                        ),
                        "cells are `#` (wall), `.` (free) or an ASCII letter (a region)",
                    ))
                }
            });
        }
    }
    if cells.iter().all(|c| *c == Cell::Wall) {
        return Err(rep.error(
            ErrorKind::EmptyMap,
            span,
            "the grid map has no free cell",
            "only walls",
            Some("mark free cells with `.` or a region letter".into()),
        ));
    }
    Ok(GridMap {
        rows: lines.len(),
        cols,
        cells,
    })
}

/// The candidate nearest to `name` by edit distance, if near enough.
pub fn did_you_mean<'a>(name: &str, candidates: impl Iterator<Item = &'a str>) -> Option<&'a str> {
    let limit = (name.chars().count() / 3).max(1) + 1;
    candidates
        .map(|c| (strsim::damerau_levenshtein(name, c), c))
        .filter(|(d, _)| *d <= limit)
        .min()
        .map(|(_, c)| c)
}
