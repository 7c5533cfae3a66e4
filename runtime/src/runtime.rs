//! `Runtime`: a validated blob and the executive's state; one decision per
//! state vector. A state that is the wrong length, not finite or outside
//! the task gives a [`Fault`] carrying the blob's safe action.

use crate::blob::{Blob, BlobError, Oracle, SafetyFilter};
use crate::executive::{self, Executive};
use crate::networks::NetOracle;
use crate::tables::TableOracle;

/// Most agents a blob may drive.
pub const MAX_AGENTS: usize = 4;

/// One step's decision: per-agent action indices and the current node.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Step {
    pub actions: [u8; MAX_AGENTS],
    pub agents: u8,
    /// The node acted in (`None` once every obligation is met): the
    /// safety filter's Avoid node while it acts.
    pub node: Option<u16>,
    /// Whether the safety filter chose the actions.
    pub filtered: bool,
}

impl Step {
    /// The actions of the agents that exist.
    pub fn agent_actions(&self) -> &[u8] {
        self.actions.get(..usize::from(self.agents)).unwrap_or(&[])
    }
}

/// What went wrong in a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FaultKind {
    WrongLength {
        expected: u16,
        got: usize,
    },
    NotFinite,
    /// The state is outside what the task covers (off the map, on a wall).
    OutsideTask,
    Executive(executive::Fault),
}

/// A failed step, with the action to take instead.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Fault {
    pub kind: FaultKind,
    pub safe: Step,
}

/// A blob ready to run.
#[derive(Clone, Debug)]
pub struct Runtime<'a> {
    /// Parsed once: the networks' layers are decoded here, not per step.
    blob: Blob<'a>,
    exec: Executive,
    /// The safety filter is acting (until its Value is back up).
    filtering: bool,
}

impl<'a> Runtime<'a> {
    /// Validates the blob; nothing is copied out of it.
    pub fn new(blob: &'a [u8]) -> Result<Self, BlobError> {
        let blob = Blob::parse(blob)?;
        Ok(Runtime {
            exec: Executive::new(&blob.graph),
            blob,
            filtering: false,
        })
    }

    pub fn blob(&self) -> &Blob<'a> {
        &self.blob
    }

    /// Back to the root node.
    pub fn reset(&mut self) {
        self.exec = Executive::new(&self.blob.graph);
        self.filtering = false;
    }

    /// The node the executive is in (`None` once done).
    pub fn node(&self) -> Option<u16> {
        match self.exec.mode() {
            executive::Mode::Node(n) | executive::Mode::Pending { node: n, .. } => Some(n),
            executive::Mode::Done => None,
        }
    }

    /// Moves the executive to `node` (e.g. the node a team agreed on);
    /// false, and no change, if the blob has no such node.
    pub fn enter_node(&mut self, node: u16) -> bool {
        if usize::from(node) >= self.blob.graph.num_nodes() {
            return false;
        }
        self.exec = Executive::at(node);
        true
    }

    fn safe_step(&self) -> Step {
        let p = &self.blob.payload;
        Step {
            actions: [p.safe_action; MAX_AGENTS],
            agents: p.agents,
            node: None,
            filtered: false,
        }
    }

    fn fault(&self, kind: FaultKind) -> Fault {
        Fault {
            kind,
            safe: self.safe_step(),
        }
    }

    /// Decides the actions for `state` (for grid tasks `[row, col]`).
    pub fn step(&mut self, state: &[f32]) -> Result<Step, Fault> {
        let p = self.blob.payload;
        if state.len() != usize::from(p.state_dim) {
            return Err(self.fault(FaultKind::WrongLength {
                expected: p.state_dim,
                got: state.len(),
            }));
        }
        if state.iter().any(|x| !x.is_finite()) {
            return Err(self.fault(FaultKind::NotFinite));
        }
        match &self.blob.oracle {
            Oracle::Grid(t) => {
                let oracle = TableOracle::new(*t);
                let cell = |v: f32| (0.0..65_536.0).contains(&v).then_some(v as usize);
                let (Some(&r), Some(&c)) = (state.first(), state.get(1)) else {
                    return Err(self.fault(FaultKind::OutsideTask));
                };
                let x = match (cell(r), cell(c)) {
                    (Some(r), Some(c)) => oracle.state_at(r, c),
                    _ => None,
                };
                let Some(x) = x else {
                    return Err(self.fault(FaultKind::OutsideTask));
                };
                let graph = self.blob.graph;
                let filtered = filter(p.safety, &mut self.filtering, &oracle, &x, |v| {
                    oracle.level(v)
                });
                let decision = match filtered {
                    Some(d) => Ok(d),
                    None => self.exec.step(&graph, &oracle, &x),
                };
                match decision {
                    Ok(d) => {
                        let mut actions = [p.safe_action; MAX_AGENTS];
                        if let Some(a) = actions.first_mut() {
                            *a = u8::try_from(d.action).unwrap_or(p.safe_action);
                        }
                        Ok(Step {
                            actions,
                            agents: p.agents,
                            node: d.node,
                            filtered: filtered.is_some(),
                        })
                    }
                    Err(e) => Err(self.fault(FaultKind::Executive(e))),
                }
            }
            Oracle::Networks(nets) => {
                let oracle = NetOracle::new(
                    nets,
                    state,
                    self.blob.graph.num_nodes(),
                    p.agents,
                    p.actions.count(),
                );
                let graph = self.blob.graph;
                let filtered = filter(p.safety, &mut self.filtering, &oracle, &(), |v| v);
                let decision = match filtered {
                    Some(d) => Ok(d),
                    None => self.exec.step(&graph, &oracle, &()),
                };
                match decision {
                    // Done (every obligation met): the safe action (hover),
                    // not joint action 0.
                    Ok(d) if d.node.is_none() => Ok(Step {
                        actions: [p.safe_action; MAX_AGENTS],
                        agents: p.agents,
                        node: None,
                        filtered: false,
                    }),
                    Ok(d) => {
                        let mut actions = [p.safe_action; MAX_AGENTS];
                        let mut joint = usize::from(d.action);
                        let a = usize::from(p.actions.count()).max(1);
                        for slot in actions.iter_mut().take(usize::from(p.agents)) {
                            *slot = joint
                                .checked_rem(a)
                                .and_then(|r| u8::try_from(r).ok())
                                .unwrap_or(p.safe_action);
                            joint = joint.checked_div(a).unwrap_or(0);
                        }
                        Ok(Step {
                            actions,
                            agents: p.agents,
                            node: d.node,
                            filtered: filtered.is_some(),
                        })
                    }
                    Err(e) => Err(self.fault(FaultKind::Executive(e))),
                }
            }
        }
    }
}

/// The safety filter's decision at `x`: the Avoid node's own action while
/// the filter acts, `None` (the executive decides) otherwise. Engages when
/// the node's Value is below `engage_below`, releases once it is at
/// `release_at` or above; a NaN Value engages it and never releases it
/// (fail safe: the Avoid policy keeps acting).
fn filter<O: executive::Oracle>(
    safety: Option<SafetyFilter>,
    filtering: &mut bool,
    oracle: &O,
    x: &O::State,
    level: impl Fn(O::Value) -> f32,
) -> Option<executive::Decision> {
    let f = safety?;
    let v = level(oracle.value(f.node, x));
    let threshold = if *filtering {
        f.release_at
    } else {
        f.engage_below
    };
    *filtering = v.partial_cmp(&threshold).is_none_or(|o| o.is_lt());
    filtering.then(|| executive::Decision {
        action: oracle.policy(f.node, x),
        node: Some(f.node),
    })
}
