//! Robustness of a normalised formula on a lasso (an ultimately periodic
//! trace: positions `0..n`, the last followed by `loop_start`), by the
//! least fixed point for `U` and the greatest for `G`; and of a finite
//! episode as every evaluation scores one ([`on_episode`]).

use rustc_hash::FxHashMap;

use super::{Arena, Fid, Node};

/// A lasso over proposition values.
pub struct Lasso<'a> {
    pub len: usize,
    pub loop_start: usize,
    /// The value of proposition `ap` at position `t`.
    pub ap: &'a dyn Fn(usize, u32) -> f64,
}

impl Lasso<'_> {
    fn succ(&self, t: usize) -> usize {
        if t + 1 < self.len {
            t + 1
        } else {
            self.loop_start
        }
    }
}

/// `ρ[f]` at every position of the lasso.
pub fn on_lasso(arena: &Arena, f: Fid, lasso: &Lasso) -> Vec<f64> {
    let mut memo = FxHashMap::default();
    eval(arena, f, lasso, &mut memo)
}

/// `ρ[f]` of a finite episode of `len` positions (`ap(t, a)`: proposition
/// `a` at position `t`), as evaluation, TL-MPPI's objective and PPO's
/// reward score one: the lasso that stays at the last position (`F r` is
/// `r` at the end and `max(r_t, ρ')` before, `G` with `min`), except that
/// a recurrence `G F φ` among the formula's top-level conjuncts counts as
/// met once `φ` has held (its robustness is `F φ`'s, the best of `φ` over
/// the episode). Why the exception: on that lasso `G F φ` asks `φ` at the
/// last position, so two recurrences whose places one cannot be at
/// together (Delivery's drone at its target and at the truck) could never
/// both be met, whatever the policy; an episode is a prefix of the
/// infinite run, and on a prefix a recurrence shows by happening. Only
/// the spec's own recurrences: a `G F` inside another operator (the
/// normal form writes the response `G (a -> F b)` with one) keeps the
/// lasso's meaning, so a response still asks every `a` to be answered.
/// `F G a` keeps its meaning too: `a` from some position to the end. −1
/// for an empty episode.
pub fn on_episode(arena: &Arena, f: Fid, len: usize, ap: &dyn Fn(usize, u32) -> f64) -> f64 {
    if len == 0 {
        return -1.0;
    }
    let lasso = Lasso {
        len,
        loop_start: len - 1,
        ap,
    };
    let mut memo = FxHashMap::default();
    let mut conjunct = |c: Fid| match arena.node(c) {
        Node::Always(p) if arena.is_eventually(*p) => eval(arena, *p, &lasso, &mut memo)[0],
        _ => eval(arena, c, &lasso, &mut memo)[0],
    };
    match arena.node(f) {
        Node::And(cs) => cs
            .iter()
            .map(|&c| conjunct(c))
            .fold(f64::INFINITY, f64::min),
        _ => conjunct(f),
    }
}

fn eval(arena: &Arena, f: Fid, tr: &Lasso, memo: &mut FxHashMap<Fid, Vec<f64>>) -> Vec<f64> {
    if let Some(v) = memo.get(&f) {
        return v.clone();
    }
    let n = tr.len;
    let v = match arena.node(f).clone() {
        Node::True => vec![1.0; n],
        Node::False => vec![-1.0; n],
        Node::Lit { ap, neg } => (0..n)
            .map(|t| if neg { -(tr.ap)(t, ap) } else { (tr.ap)(t, ap) })
            .collect(),
        Node::And(cs) | Node::Or(cs) => {
            let is_and = matches!(arena.node(f), Node::And(_));
            let mut acc = eval(arena, cs[0], tr, memo);
            for &c in &cs[1..] {
                let o = eval(arena, c, tr, memo);
                for (a, b) in acc.iter_mut().zip(o) {
                    *a = if is_and { a.min(b) } else { a.max(b) };
                }
            }
            acc
        }
        Node::Next(p) => {
            let pv = eval(arena, p, tr, memo);
            (0..n).map(|t| pv[tr.succ(t)]).collect()
        }
        Node::Until(l, r) => {
            let (lv, rv) = (eval(arena, l, tr, memo), eval(arena, r, tr, memo));
            fixed_point(tr, f64::NEG_INFINITY, |v, t| {
                rv[t].max(lv[t].min(v[tr.succ(t)]))
            })
        }
        Node::Always(p) => {
            let pv = eval(arena, p, tr, memo);
            fixed_point(tr, f64::INFINITY, |v, t| pv[t].min(v[tr.succ(t)]))
        }
    };
    memo.insert(f, v.clone());
    v
}

/// Iterates `v[t] = step(v, t)` from `init` (backwards, in place) until
/// stable; on a lasso that takes at most `len + 1` passes.
fn fixed_point(tr: &Lasso, init: f64, step: impl Fn(&[f64], usize) -> f64) -> Vec<f64> {
    let mut v = vec![init; tr.len];
    for _ in 0..=tr.len + 1 {
        let mut changed = false;
        for t in (0..tr.len).rev() {
            let new = step(&v, t);
            if new != v[t] {
                v[t] = new;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    v
}
