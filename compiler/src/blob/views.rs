//! Agent-centred views of the state vector, for a team's shared actor.
//!
//! A shared actor is one network that every agent of a team runs on its
//! own view of the state: the state vector with the agents relabelled so
//! that the agent acting is agent 0 and the others follow in turn
//! (agent `i`'s view relabels agent `(i + k) mod N` as agent `k`), then
//! the node's one-hot, then a one-hot of the agent (heterogeneous teams
//! still tell their members apart). Only alike members are relabelled
//! into each other's places: members whose signals are scaled alike (the
//! networks' input scales are folded into the first layer per input, so a
//! number may only move to an input of its own scale). In a team of
//! unlike members (Delivery's two drones and slow truck) each class of
//! alike members rotates within itself: a drone reads itself as the first
//! drone, the truck keeps its place. What one agent learns about, say,
//! keeping off a box then holds for every agent, where a joint actor
//! must learn it once per agent from different inputs.
//!
//! A view is an index per state number: view `i`'s number `j` is the
//! state's number `index[i·dim + j]`. It is derived from the signal names
//! and the simulator's tokens: every `agent<k>` (or `herder<k>`) token in
//! a name is relabelled, and so is every token the simulator declares as
//! numbering a member's own signals ([`owned_tokens`]: Delivery's drone
//! `k` owns `target<k>.pos` and the predicates `ag<k>_…`, so a drone reads
//! its own target where the first drone's is); a pair signal whose
//! relabelled agents come out in the other order
//! (`agent2.distance_to_agent0`) is read from the name in the schema's
//! order (`agent0.distance_to_agent2`). Signals that name no member (the
//! double integrator's targets, which any agent may reach, and the team's
//! predicates) keep their place. The compiler writes
//! the index into the blob; the runtime's [`dvg_runtime::networks`] reads
//! it back; the trainer builds its inputs through the same
//! [`AgentViews::write`].

use super::props::StateLayout;
use crate::spec::EnvKind;

/// Prefixes of the names of a team's members, per simulator.
pub(crate) const MEMBER_PREFIXES: [&str; 2] = ["agent", "herder"];

/// The tokens besides the member prefix that number a member's own
/// signals in `env`'s schema (none: only `agent<k>` / `herder<k>` do).
pub fn owned_tokens(env: &EnvKind) -> &'static [&'static str] {
    match env {
        EnvKind::Delivery { .. } => &dvg_sim::delivery::OWNED_TOKENS,
        _ => &[],
    }
}

/// The tokens a view relabels: the members' prefix and the tokens of
/// their own signals.
#[derive(Clone, Copy)]
struct Tokens<'t> {
    member: &'t str,
    owned: &'t [&'t str],
}

/// Why a spec's state has no agent views.
#[derive(Clone, Debug, thiserror::Error, PartialEq, Eq)]
pub enum ViewError {
    #[error("a shared actor needs a team: this env has {0} agent")]
    OneAgent(usize),
    #[error("no signal names the team's members `agent0`…`agent{last}` (or `herder0`…); a shared actor relabels them", last = .0 - 1)]
    NoMembers(usize),
    #[error("signal `{0}` relabelled for agent {1} is `{2}`, which the state does not have; a shared actor needs every member's signals")]
    Missing(String, usize, String),
    #[error("no two members of the team are alike (the same signals, scaled alike), so there is nothing to share; leave the actor joint")]
    NoneAlike,
    #[error("the state's {0} numbers outgrow the views' 16-bit indices")]
    TooWide(usize),
    #[error(
        "a view moves a number to an input of another scale (a position to a velocity's place)"
    )]
    Scales,
}

/// The views of every agent of a team: `agents × dim` state indices.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct AgentViews {
    agents: usize,
    dim: usize,
    index: Vec<u16>,
}

impl AgentViews {
    /// The views of a team of `agents` over the state `layout`, members
    /// alike when every number of theirs has the same `scales` entry as
    /// its counterpart (no `scales`: all alike); `owned` are the tokens
    /// besides the member prefix that number a member's own signals
    /// ([`owned_tokens`]).
    pub fn of(
        layout: &StateLayout,
        agents: usize,
        scales: &[f32],
        owned: &[&str],
    ) -> Result<Self, ViewError> {
        if agents < 2 {
            return Err(ViewError::OneAgent(agents));
        }
        if layout.dim > usize::from(u16::MAX) {
            return Err(ViewError::TooWide(layout.dim));
        }
        let prefix = MEMBER_PREFIXES
            .into_iter()
            .find(|p| {
                (0..agents).all(|k| {
                    let token = format!("{p}{k}.");
                    layout.signals.iter().any(|s| s.0.starts_with(&token))
                })
            })
            .ok_or(ViewError::NoMembers(agents))?;
        let tokens = Tokens {
            member: prefix,
            owned,
        };
        let classes = alike_classes(layout, tokens, agents, scales);
        if classes.iter().all(|c| c.len() < 2) {
            return Err(ViewError::NoneAlike);
        }
        let mut index = Vec::with_capacity(agents * layout.dim);
        for agent in 0..agents {
            // Agent `agent` at place `p` of its class reads the member `p`
            // places on from each place of it; other classes stay.
            let mut member_at: Vec<usize> = (0..agents).collect();
            if let Some(class) = classes.iter().find(|c| c.contains(&agent)) {
                let p = class.iter().position(|&m| m == agent).unwrap_or(0);
                for (q, &m) in class.iter().enumerate() {
                    member_at[m] = class[(q + p) % class.len()];
                }
            }
            for (name, _, width) in &layout.signals {
                let renamed = relabel(name, tokens, &member_at);
                let (start, w) = find_relabelled(layout, name, tokens, &member_at)
                    .ok_or_else(|| ViewError::Missing(name.clone(), agent, renamed.clone()))?;
                if w != *width {
                    return Err(ViewError::Missing(name.clone(), agent, renamed));
                }
                // `dim` fits u16, checked above.
                index.extend((start..start + w).map(|k| k as u16));
            }
        }
        Ok(AgentViews {
            agents,
            dim: layout.dim,
            index,
        })
    }

    /// Rebuilds views from a blob's or a checkpoint's index, checking it.
    pub fn from_index(agents: usize, dim: usize, index: Vec<u16>) -> Option<Self> {
        let fits = agents >= 2
            && index.len() == agents.checked_mul(dim)?
            && index.iter().all(|&k| usize::from(k) < dim);
        fits.then_some(AgentViews { agents, dim, index })
    }

    pub fn agents(&self) -> usize {
        self.agents
    }

    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Agent `i`'s view: the state index of each of its numbers.
    pub fn view(&self, agent: usize) -> &[u16] {
        self.index
            .get(agent * self.dim..(agent + 1) * self.dim)
            .unwrap_or(&[])
    }

    /// The flat index, `agents × dim` (what the blob stores).
    pub fn index(&self) -> &[u16] {
        &self.index
    }

    /// Width of the shared actor's input given a one-hot of `hot` beside
    /// the state: the view, the one-hot, the agent's one-hot.
    pub fn inputs(&self, hot: usize) -> usize {
        self.dim + hot + self.agents
    }

    /// Writes agent `agent`'s input from one joint input row `x` (the state
    /// then a one-hot of `x.len() − dim`): its view of the state, the same
    /// one-hot, then the agent's one-hot. `out` is [`AgentViews::inputs`]
    /// wide.
    pub fn write(&self, x: &[f32], agent: usize, out: &mut [f32]) {
        let (state, hot) = x.split_at(self.dim.min(x.len()));
        let (o_state, rest) = out.split_at_mut(self.dim.min(out.len()));
        for (o, &k) in o_state.iter_mut().zip(self.view(agent)) {
            *o = state.get(usize::from(k)).copied().unwrap_or(0.0);
        }
        let (o_hot, o_agent) = rest.split_at_mut(hot.len().min(rest.len()));
        o_hot.copy_from_slice(&hot[..o_hot.len()]);
        for (k, o) in o_agent.iter_mut().enumerate() {
            *o = f32::from(u8::from(k == agent));
        }
    }

    /// Every agent's input of `rows` joint input rows (`x`: rows × (dim +
    /// hot)), row `r · agents + i` agent `i`'s of row `r` — so that the
    /// shared actor's outputs, 9 a row, lie as a joint actor's would (the
    /// agents' logits of a row back to back).
    pub fn expand(&self, x: &[f32], rows: usize) -> Vec<f32> {
        let width = x.len() / rows.max(1);
        let hot = width.saturating_sub(self.dim);
        let inputs = self.inputs(hot);
        let mut out = vec![0.0f32; rows * self.agents * inputs];
        for (r, row) in x.chunks_exact(width.max(1)).take(rows).enumerate() {
            for agent in 0..self.agents {
                let at = (r * self.agents + agent) * inputs;
                self.write(row, agent, &mut out[at..at + inputs]);
            }
        }
        out
    }
}

/// The team's members in classes of alike members (ascending): members
/// `k` and `l` are alike when each signal of `k` has the scale of the
/// signal of `l` its name relabels to (all alike without `scales`).
fn alike_classes(
    layout: &StateLayout,
    tokens: Tokens,
    agents: usize,
    scales: &[f32],
) -> Vec<Vec<usize>> {
    let alike = |k: usize, l: usize| {
        let mut swap: Vec<usize> = (0..agents).collect();
        swap.swap(k, l);
        let token = format!("{}{k}.", tokens.member);
        layout
            .signals
            .iter()
            .filter(|s| s.0.starts_with(&token))
            .all(
                |(name, start, width)| match find_relabelled(layout, name, tokens, &swap) {
                    Some((other, w)) if w == *width => (0..*width)
                        .all(|j| scales.get(start + j).copied() == scales.get(other + j).copied()),
                    _ => false,
                },
            )
    };
    let mut classes: Vec<Vec<usize>> = Vec::new();
    for m in 0..agents {
        match classes.iter_mut().find(|c| alike(c[0], m)) {
            Some(c) => c.push(m),
            None => classes.push(vec![m]),
        }
    }
    classes
}

/// Where the signal `name` relabelled by `member_at` lies (start, width),
/// a pair signal read under the name of the pair in the schema's order.
fn find_relabelled(
    layout: &StateLayout,
    name: &str,
    tokens: Tokens,
    member_at: &[usize],
) -> Option<(usize, usize)> {
    let renamed = relabel(name, tokens, member_at);
    layout
        .find(&renamed)
        .or_else(|| swap_pair(&renamed, tokens.member).and_then(|n| layout.find(&n)))
}

/// `name` with every `<token><k>` (a token of `tokens` at the start of a
/// word, followed by a member's number) read as the member it is in an
/// agent's view: `<token><member_at[k]>`. One pass from the left; where
/// two tokens match at a place the longer is taken (`ag` is a prefix of
/// `agent`).
fn relabel(name: &str, tokens: Tokens, member_at: &[usize]) -> String {
    let mut out = String::with_capacity(name.len());
    let mut rest = name;
    let mut word_start = true;
    while let Some(c) = rest.chars().next() {
        let numbered = std::iter::once(tokens.member)
            .chain(tokens.owned.iter().copied())
            .filter(|t| {
                word_start
                    && rest
                        .strip_prefix(t)
                        .is_some_and(|tail| tail.starts_with(|c: char| c.is_ascii_digit()))
            })
            .max_by_key(|t| t.len());
        let Some(token) = numbered else {
            out.push(c);
            rest = &rest[c.len_utf8()..];
            word_start = !c.is_ascii_alphanumeric();
            continue;
        };
        let tail = &rest[token.len()..];
        let digits = tail.chars().take_while(char::is_ascii_digit).count();
        out.push_str(token);
        match tail[..digits]
            .parse::<usize>()
            .ok()
            .and_then(|k| member_at.get(k))
        {
            Some(m) => out.push_str(&m.to_string()),
            None => out.push_str(&tail[..digits]),
        }
        rest = &tail[digits..];
        word_start = false;
    }
    out
}

/// A pair signal's name with its two members swapped
/// (`agent2.distance_to_agent0` → `agent0.distance_to_agent2`), or none
/// where the name does not name exactly two.
fn swap_pair(name: &str, prefix: &str) -> Option<String> {
    let members: Vec<(usize, usize)> = name
        .match_indices(prefix)
        .map(|(at, _)| {
            let start = at + prefix.len();
            let len = name[start..]
                .chars()
                .take_while(char::is_ascii_digit)
                .count();
            (start, len)
        })
        .filter(|&(_, len)| len > 0)
        .collect();
    let [(a, la), (b, lb)] = members.as_slice() else {
        return None;
    };
    Some(format!(
        "{}{}{}{}{}",
        &name[..*a],
        &name[*b..b + lb],
        &name[a + la..*b],
        &name[*a..a + la],
        &name[b + lb..]
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layout(names: &[(&str, usize)]) -> StateLayout {
        let mut at = 0;
        let signals = names
            .iter()
            .map(|&(n, w)| {
                let s = (n.to_string(), at, w);
                at += w;
                s
            })
            .collect();
        StateLayout { signals, dim: at }
    }

    /// Three agents with a position each and their pairwise distances,
    /// the views written out by hand.
    #[test]
    fn views_relabel_members_and_pairs() {
        let l = layout(&[
            ("agent0.pos", 2),
            ("agent0.distance_to_agent1", 1),
            ("agent0.distance_to_agent2", 1),
            ("agent1.pos", 2),
            ("agent1.distance_to_agent2", 1),
            ("agent2.pos", 2),
            ("target0", 1),
        ]);
        // Numbers: a0.pos 0 1, d01 2, d02 3, a1.pos 4 5, d12 6, a2.pos 7 8, t 9.
        let v = AgentViews::of(&l, 3, &[], &[]).unwrap();
        assert_eq!(v.view(0), &[0, 1, 2, 3, 4, 5, 6, 7, 8, 9]);
        // Agent 1: its own pos, d12, d10 = d01, then agent 2 (d20 = d02), agent 0.
        assert_eq!(v.view(1), &[4, 5, 6, 2, 7, 8, 3, 0, 1, 9]);
        // Agent 2: pos, d20 = d02, d21 = d12, then agent 0 (d01), agent 1.
        assert_eq!(v.view(2), &[7, 8, 3, 6, 0, 1, 2, 4, 5, 9]);
        let x: Vec<f32> = (0..10).map(|k| k as f32).chain([0.0, 4.0]).collect();
        let mut out = vec![f32::NAN; v.inputs(2)];
        v.write(&x, 2, &mut out);
        assert_eq!(
            out,
            [7.0, 8.0, 3.0, 6.0, 0.0, 1.0, 2.0, 4.0, 5.0, 9.0, 0.0, 4.0, 0.0, 0.0, 1.0]
        );
        let e = v.expand(&x, 1);
        assert_eq!(&e[2 * 15..], &out[..]);
    }

    /// Two fast members and a slow one (its velocity scaled apart, as
    /// Delivery's truck): the fast two swap places, the slow one keeps its
    /// own in every view.
    #[test]
    fn unlike_members_keep_their_places() {
        let l = layout(&[
            ("agent0.vel", 1),
            ("agent1.vel", 1),
            ("agent2.vel", 1),
            ("target0", 1),
        ]);
        let v = AgentViews::of(&l, 3, &[1.0, 1.0, 10.0, 1.0], &[]).unwrap();
        assert_eq!(v.view(0), &[0, 1, 2, 3]);
        assert_eq!(v.view(1), &[1, 0, 2, 3]);
        assert_eq!(v.view(2), &[0, 1, 2, 3]);
        // All alike: the rotation.
        let v = AgentViews::of(&l, 3, &[1.0; 4], &[]).unwrap();
        assert_eq!(v.view(2), &[2, 0, 1, 3]);
    }

    /// Delivery's layout in small: two drones owning a target and two
    /// predicates each (`target<k>`, `ag<k>_…`), a truck scaled apart, a
    /// team predicate. The drones' views, written out by hand: drone 1
    /// reads its own target and predicates where drone 0's are; without
    /// the owned tokens it would read drone 0's.
    #[test]
    fn owned_signals_move_with_their_member() {
        let l = layout(&[
            ("agent0.vel", 1),
            ("agent1.vel", 1),
            ("agent2.vel", 1),
            ("target0.pos", 2),
            ("target1.pos", 2),
            ("ag0_target0", 1),
            ("ag1_target1", 1),
            ("ag0_base", 1),
            ("ag1_base", 1),
            ("aerial_collide", 1),
        ]);
        // Numbers: v0 0, v1 1, v2 2, t0 3 4, t1 5 6, a0t0 7, a1t1 8,
        // a0b 9, a1b 10, collide 11.
        let mut scales = [1.0; 12];
        scales[2] = 10.0;
        let owned = ["target", "ag"];
        let v = AgentViews::of(&l, 3, &scales, &owned).unwrap();
        assert_eq!(v.view(0), &[0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11]);
        assert_eq!(v.view(1), &[1, 0, 2, 5, 6, 3, 4, 8, 7, 10, 9, 11]);
        assert_eq!(v.view(2), &[0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11]);
        let plain = AgentViews::of(&l, 3, &scales, &[]).unwrap();
        assert_eq!(plain.view(1), &[1, 0, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11]);
        // A token only starts a word: `flag0` names no member.
        let l = layout(&[("agent0.x", 1), ("agent1.x", 1), ("flag0", 1), ("flag1", 1)]);
        let v = AgentViews::of(&l, 2, &[], &["ag"]).unwrap();
        assert_eq!(v.view(1), &[1, 0, 2, 3]);
    }

    #[test]
    fn views_refuse_what_they_cannot_relabel() {
        let l = layout(&[("agent0.pos", 2), ("agent1.pos", 2), ("agent0.extra", 1)]);
        // agent0 has a signal agent1 lacks: no two members are alike.
        assert_eq!(AgentViews::of(&l, 2, &[], &[]), Err(ViewError::NoneAlike));
        assert_eq!(AgentViews::of(&l, 1, &[], &[]), Err(ViewError::OneAgent(1)));
        assert_eq!(
            AgentViews::of(&layout(&[("pos", 2)]), 2, &[], &[]),
            Err(ViewError::NoMembers(2))
        );
        assert!(AgentViews::from_index(2, 2, vec![0, 1, 1, 2]).is_none());
        assert!(AgentViews::from_index(2, 2, vec![0, 1, 1, 0]).is_some());
    }
}
