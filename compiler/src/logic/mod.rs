//! Normal form of formulas: negation normal form over `& | X U G` with
//! hash-consed nodes, so equal formulas are equal ids.
//!
//! Every rewrite here preserves robustness (not only truth); the property
//! test in `tests/robustness.rs` checks that on random lasso traces.
//! Rewrites: `F p = true U p`, `p R q = G q | (q U (p & q))`, `->`, `<->`,
//! negation pushed to the literals (`!X p = X !p`, `!(p U q) = !p R !q`),
//! constant folding, flattening, sorting and de-duplication of `&`/`|`,
//! `G` distributed over `&`, `G X p = X G p`, `X p & X q = X (p & q)`,
//! `X p | X q = X (p | q)`, absorption (`p & (p | q) = p`, `p | (p & q) = p`,
//! `p & G p = G p`, `p | G p = p`),
//! `G G p = G p`, `F (q U r) = F r`, `p U (p U r) = p U r`, `p U p = p`,
//! `G F G p = F G p`, `F G F p = G F p` and `G (p R q) = G q`.
//!
//! Two rewrites bring `G` of a disjunction with one temporal part into the
//! decomposable class (π propositional):
//!
//! - `G (π | G b) = G π | (π U G b)`. If π holds forever, both sides hold;
//!   otherwise let k be the first position where π fails: the left side
//!   needs `G b` at k and π before it, which is `π U G b`; conversely both
//!   disjuncts of the right give `π | G b` at every position.
//! - `G (π | F b) = G F b | G π | F (b & X G π)` (the response `G (a -> F
//!   b)` with `π = !a`), for propositional `b`. If b recurs, every position
//!   sees a later b; if b never holds, π must hold everywhere; otherwise at
//!   the last b, π holds from the next position on. Conversely each
//!   disjunct gives `π | F b` at every position.
//!
//! Both arguments use π, b and their literals only as independent atoms
//! (no `p | !p = true`), so they are identities of min/max expressions
//! over a distributive lattice: robustness, not only truth, is equal at
//! every position (a lattice identity holds in every distributive lattice
//! when it holds in the two-element one).
//! Untils stay standard (Spot's); the HJR form is used only by valtr
//! inside loop groups.

pub mod buchi;
pub mod robustness;

use rustc_hash::FxHashMap;

use crate::spec::{FKind, Formula, Span};

/// A normalised formula, an index into its [`Arena`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Fid(u32);

impl Fid {
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// One normalised formula node; `F p` is `Until(true, p)`.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Node {
    True,
    False,
    Lit {
        ap: u32,
        neg: bool,
    },
    /// Two or more children, sorted by id, no duplicates.
    And(Box<[Fid]>),
    /// Two or more children, sorted by id, no duplicates.
    Or(Box<[Fid]>),
    Next(Fid),
    Until(Fid, Fid),
    Always(Fid),
}

/// Hash-consed storage of normalised formulas.
#[derive(Clone, Debug)]
pub struct Arena {
    nodes: Vec<Node>,
    /// Whether each node is purely propositional (no temporal operator).
    pp: Vec<bool>,
    /// Source span of the formula a node was first made from, if any.
    origin: Vec<Option<Span>>,
    index: FxHashMap<Node, Fid>,
    aps: Vec<String>,
    current_span: Option<Span>,
}

impl Arena {
    /// An empty arena over the given proposition names.
    pub fn new(aps: &[&str]) -> Self {
        let mut a = Arena {
            nodes: Vec::new(),
            pp: Vec::new(),
            origin: Vec::new(),
            index: FxHashMap::default(),
            aps: aps.iter().map(|s| s.to_string()).collect(),
            current_span: None,
        };
        a.intern(Node::True);
        a.intern(Node::False);
        a
    }

    pub fn node(&self, f: Fid) -> &Node {
        &self.nodes[f.index()]
    }

    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Purely propositional: no `X`, `U` or `G` inside.
    pub fn is_pp(&self, f: Fid) -> bool {
        self.pp[f.index()]
    }

    pub fn origin(&self, f: Fid) -> Option<Span> {
        self.origin[f.index()]
    }

    pub fn ap_names(&self) -> &[String] {
        &self.aps
    }

    fn intern(&mut self, node: Node) -> Fid {
        if let Some(&id) = self.index.get(&node) {
            return id;
        }
        let pp = match &node {
            Node::True | Node::False | Node::Lit { .. } => true,
            Node::And(cs) | Node::Or(cs) => cs.iter().all(|c| self.pp[c.index()]),
            Node::Next(_) | Node::Until(..) | Node::Always(_) => false,
        };
        let id = Fid(self.nodes.len() as u32);
        self.nodes.push(node.clone());
        self.pp.push(pp);
        self.origin.push(self.current_span);
        self.index.insert(node, id);
        id
    }

    pub fn tt(&self) -> Fid {
        Fid(0)
    }

    pub fn ff(&self) -> Fid {
        Fid(1)
    }

    pub fn lit(&mut self, ap: u32, neg: bool) -> Fid {
        self.intern(Node::Lit { ap, neg })
    }

    /// The children of a conjunction, or the formula itself.
    pub fn conjuncts(&self, f: Fid) -> Vec<Fid> {
        match self.node(f) {
            Node::And(cs) => cs.to_vec(),
            Node::True => Vec::new(),
            _ => vec![f],
        }
    }

    /// `&` of the parts, simplified.
    pub fn and(&mut self, parts: impl IntoIterator<Item = Fid>) -> Fid {
        self.junction(parts.into_iter().collect(), true)
    }

    /// `|` of the parts, simplified.
    pub fn or(&mut self, parts: impl IntoIterator<Item = Fid>) -> Fid {
        self.junction(parts.into_iter().collect(), false)
    }

    fn junction(&mut self, parts: Vec<Fid>, is_and: bool) -> Fid {
        let (unit, zero) = if is_and {
            (self.tt(), self.ff())
        } else {
            (self.ff(), self.tt())
        };
        let mut flat = Vec::with_capacity(parts.len());
        for p in parts {
            match self.node(p) {
                Node::And(cs) if is_and => flat.extend_from_slice(cs),
                Node::Or(cs) if !is_and => flat.extend_from_slice(cs),
                _ => flat.push(p),
            }
        }
        if flat.contains(&zero) {
            return zero;
        }
        flat.retain(|&p| p != unit);
        self.sort_dedup(&mut flat);
        // X p & X q = X (p & q); X p | X q = X (p | q).
        let nexts: Vec<Fid> = flat
            .iter()
            .filter_map(|&p| match self.node(p) {
                Node::Next(inner) => Some(*inner),
                _ => None,
            })
            .collect();
        if nexts.len() > 1 {
            flat.retain(|&p| !matches!(self.node(p), Node::Next(_)));
            let inner = self.junction(nexts, is_and);
            let merged = self.next(inner);
            if merged == zero {
                return zero;
            }
            if merged != unit {
                flat.push(merged);
            }
            self.sort_dedup(&mut flat);
        }
        // Lattice absorption: p & (p | q) = p; p | (p & q) = p.
        if flat.len() > 1 {
            let dual_children = |a: &Arena, c: Fid| -> Option<Box<[Fid]>> {
                match a.node(c) {
                    Node::Or(cs) if is_and => Some(cs.clone()),
                    Node::And(cs) if !is_and => Some(cs.clone()),
                    _ => None,
                }
            };
            let drop: Vec<Fid> = flat
                .iter()
                .copied()
                .filter(|&c| {
                    dual_children(self, c).is_some_and(|cs| cs.iter().any(|d| flat.contains(d)))
                })
                .collect();
            flat.retain(|p| !drop.contains(p));
        }
        // Absorption: p & G p = G p; p | G p = p.
        if flat.len() > 1 {
            let always_of = |a: &Arena, p: Fid| a.index.get(&Node::Always(p)).copied();
            if is_and {
                let drop: Vec<Fid> = flat
                    .iter()
                    .copied()
                    .filter(|&p| always_of(self, p).is_some_and(|g| flat.contains(&g)))
                    .collect();
                flat.retain(|p| !drop.contains(p));
            } else {
                let drop: Vec<Fid> = flat
                    .iter()
                    .copied()
                    .filter(|&g| match self.node(g) {
                        Node::Always(p) => flat.contains(p),
                        _ => false,
                    })
                    .collect();
                flat.retain(|p| !drop.contains(p));
            }
        }
        match flat.len() {
            0 => unit,
            1 => flat[0],
            _ => {
                let node = if is_and {
                    Node::And(flat.into_boxed_slice())
                } else {
                    Node::Or(flat.into_boxed_slice())
                };
                self.intern(node)
            }
        }
    }

    /// Sorts by [`Arena::compare`] and drops repeats (equal formulas are
    /// equal ids, so repeats are adjacent).
    fn sort_dedup(&self, parts: &mut Vec<Fid>) {
        parts.sort_by(|&a, &b| self.compare(a, b));
        parts.dedup();
    }

    /// The canonical order of formulas: by structure, propositions in
    /// declaration order, so the normal form does not depend on the order
    /// the user wrote the conjuncts in. Literals come first, then
    /// junctions, `X`, `U` (so `F`) and `G`.
    pub fn compare(&self, a: Fid, b: Fid) -> std::cmp::Ordering {
        use std::cmp::Ordering;
        if a == b {
            return Ordering::Equal;
        }
        let rank = |n: &Node| match n {
            Node::True => 0,
            Node::False => 1,
            Node::Lit { .. } => 2,
            Node::Or(_) => 3,
            Node::And(_) => 4,
            Node::Next(_) => 5,
            Node::Until(..) => 6,
            Node::Always(_) => 7,
        };
        let seq = |xs: &[Fid], ys: &[Fid]| {
            for (&x, &y) in xs.iter().zip(ys) {
                let o = self.compare(x, y);
                if o != Ordering::Equal {
                    return o;
                }
            }
            xs.len().cmp(&ys.len())
        };
        let (na, nb) = (self.node(a), self.node(b));
        match (na, nb) {
            (Node::Lit { ap: x, neg: nx }, Node::Lit { ap: y, neg: ny }) => (x, nx).cmp(&(y, ny)),
            (Node::And(xs), Node::And(ys)) | (Node::Or(xs), Node::Or(ys)) => seq(xs, ys),
            (Node::Next(x), Node::Next(y)) | (Node::Always(x), Node::Always(y)) => {
                self.compare(*x, *y)
            }
            (Node::Until(l1, r1), Node::Until(l2, r2)) => seq(&[*r1, *l1], &[*r2, *l2]),
            _ => rank(na).cmp(&rank(nb)),
        }
    }

    pub fn next(&mut self, p: Fid) -> Fid {
        match self.node(p) {
            Node::True | Node::False => p,
            _ => self.intern(Node::Next(p)),
        }
    }

    /// Standard (Spot) until.
    pub fn until(&mut self, l: Fid, r: Fid) -> Fid {
        let (tt, ff) = (self.tt(), self.ff());
        if r == tt || r == ff || l == ff || l == r {
            return r;
        }
        match self.node(r).clone() {
            // F (q U r) = F r
            Node::Until(_, inner) if l == tt => return self.until(tt, inner),
            // p U (p U r) = p U r
            Node::Until(l2, _) if l2 == l => return r,
            // F G F p = G F p
            Node::Always(inner) if l == tt && self.is_eventually(inner) => return r,
            _ => {}
        }
        self.intern(Node::Until(l, r))
    }

    pub fn eventually(&mut self, p: Fid) -> Fid {
        let tt = self.tt();
        self.until(tt, p)
    }

    pub(crate) fn is_eventually(&self, f: Fid) -> bool {
        matches!(self.node(f), Node::Until(l, _) if *l == self.tt())
    }

    pub fn always(&mut self, p: Fid) -> Fid {
        match self.node(p).clone() {
            Node::True | Node::False | Node::Always(_) => p,
            Node::And(cs) => {
                let parts: Vec<Fid> = cs.iter().map(|&c| self.always(c)).collect();
                self.and(parts)
            }
            Node::Next(inner) => {
                let g = self.always(inner);
                self.next(g)
            }
            // G F G p = F G p
            Node::Until(l, r) if l == self.tt() && matches!(self.node(r), Node::Always(_)) => p,
            Node::Or(cs) => self.always_or(p, &cs),
            _ => self.intern(Node::Always(p)),
        }
    }

    /// `G` of a disjunction `π | t` with one temporal part `t` and the
    /// propositional rest `π` (see the module doc for the argument):
    ///
    /// - `G (π | G b) = G π | (π U G b)`;
    /// - `G (π | F b) = G F b | G π | F (b & X G π)` for propositional `b`
    ///   (the response `G (a -> F b)`).
    ///
    /// Anything else under `G` stays as it is.
    fn always_or(&mut self, p: Fid, cs: &[Fid]) -> Fid {
        let (props, temporal): (Vec<Fid>, Vec<Fid>) = cs.iter().partition(|&&c| self.is_pp(c));
        let [t] = temporal[..] else {
            return self.intern(Node::Always(p));
        };
        let pi = self.or(props);
        // `G x & G y` is how the normal form writes `G (x & y)`.
        let always_of = |a: &Self, f: Fid| match a.node(f) {
            Node::Always(b) => Some(vec![*b]),
            Node::And(cs) => cs
                .iter()
                .map(|&c| match a.node(c) {
                    Node::Always(b) => Some(*b),
                    _ => None,
                })
                .collect(),
            _ => None,
        };
        if let Some(bs) = always_of(self, t) {
            let b = self.and(bs);
            let g_pi = self.always(pi);
            let g_b = self.always(b);
            let until = self.until(pi, g_b);
            return self.or([g_pi, until]);
        }
        match self.node(t).clone() {
            Node::Until(l, b) if l == self.tt() && self.is_pp(b) => {
                let f_b = self.eventually(b);
                let gf_b = self.always(f_b);
                let g_pi = self.always(pi);
                let next = self.next(g_pi);
                let last = self.and([b, next]);
                let f_last = self.eventually(last);
                self.or([gf_b, g_pi, f_last])
            }
            _ => self.intern(Node::Always(p)),
        }
    }

    /// `p R q = G q | (q U (p & q))`.
    pub fn release(&mut self, p: Fid, q: Fid) -> Fid {
        let g = self.always(q);
        let pq = self.and([p, q]);
        let u = self.until(q, pq);
        self.or([g, u])
    }

    /// Back to the surface syntax (`true U p` prints as `F p`).
    pub fn to_formula(&self, f: Fid) -> Formula {
        let fold = |cs: &[Fid], and: bool| {
            let mut it = cs.iter().map(|&c| self.to_formula(c));
            let first =
                it.next()
                    .unwrap_or(Formula::new(if and { FKind::True } else { FKind::False }));
            it.fold(first, |acc, c| {
                Formula::new(if and {
                    FKind::And(Box::new(acc), Box::new(c))
                } else {
                    FKind::Or(Box::new(acc), Box::new(c))
                })
            })
        };
        match self.node(f) {
            Node::True => Formula::new(FKind::True),
            Node::False => Formula::new(FKind::False),
            Node::Lit { ap, neg } => {
                let a = Formula::ap(&self.aps[*ap as usize]);
                if *neg {
                    Formula::negate(a)
                } else {
                    a
                }
            }
            Node::And(cs) => fold(cs, true),
            Node::Or(cs) => fold(cs, false),
            Node::Next(p) => Formula::new(FKind::Next(Box::new(self.to_formula(*p)))),
            Node::Until(l, r) if *l == self.tt() => {
                Formula::new(FKind::Eventually(Box::new(self.to_formula(*r))))
            }
            Node::Until(l, r) => Formula::new(FKind::Until(
                Box::new(self.to_formula(*l)),
                Box::new(self.to_formula(*r)),
            )),
            Node::Always(p) => Formula::new(FKind::Always(Box::new(self.to_formula(*p)))),
        }
    }

    /// The formula in Spot syntax.
    pub fn print(&self, f: Fid) -> String {
        crate::spec::print_formula(&self.to_formula(f))
    }

    /// Normalises a surface formula; a proposition the arena does not know
    /// yet is added to its names.
    pub fn normalize(&mut self, f: &Formula) -> Fid {
        self.norm(f, false)
    }

    fn norm(&mut self, f: &Formula, neg: bool) -> Fid {
        let saved = self.current_span;
        self.current_span = Some(f.span);
        let out = self.norm_inner(f, neg);
        self.current_span = saved;
        out
    }

    fn norm_inner(&mut self, f: &Formula, neg: bool) -> Fid {
        match &f.kind {
            FKind::True => {
                if neg {
                    self.ff()
                } else {
                    self.tt()
                }
            }
            FKind::False => {
                if neg {
                    self.tt()
                } else {
                    self.ff()
                }
            }
            FKind::Ap(name) => {
                let ap = match self.aps.iter().position(|a| a == name) {
                    Some(i) => i,
                    None => {
                        self.aps.push(name.clone());
                        self.aps.len() - 1
                    }
                };
                self.lit(ap as u32, neg)
            }
            FKind::Not(a) => self.norm(a, !neg),
            FKind::And(a, b) | FKind::Or(a, b) => {
                let (x, y) = (self.norm(a, neg), self.norm(b, neg));
                let is_and = matches!(f.kind, FKind::And(..)) != neg;
                self.junction(vec![x, y], is_and)
            }
            // a -> b = !a | b
            FKind::Implies(a, b) => {
                let (x, y) = (self.norm(a, !neg), self.norm(b, neg));
                if neg {
                    self.and([x, y])
                } else {
                    self.or([x, y])
                }
            }
            // a <-> b = (!a | b) & (a | !b); negated: (a & !b) | (!a & b)
            FKind::Iff(a, b) => {
                let (pa, na) = (self.norm(a, false), self.norm(a, true));
                let (pb, nb) = (self.norm(b, false), self.norm(b, true));
                if neg {
                    let l = self.and([pa, nb]);
                    let r = self.and([na, pb]);
                    self.or([l, r])
                } else {
                    let l = self.or([na, pb]);
                    let r = self.or([pa, nb]);
                    self.and([l, r])
                }
            }
            FKind::Next(a) => {
                let x = self.norm(a, neg);
                self.next(x)
            }
            FKind::Eventually(a) | FKind::Always(a) => {
                let is_f = matches!(f.kind, FKind::Eventually(_)) != neg;
                if is_f {
                    let x = self.norm(a, neg);
                    self.eventually(x)
                } else {
                    // G (p R q) = G q
                    let x = match release_parts(a, neg) {
                        Some((q, qneg)) => self.norm(q, qneg),
                        None => self.norm(a, neg),
                    };
                    self.always(x)
                }
            }
            FKind::Until(a, b) => {
                let (x, y) = (self.norm(a, neg), self.norm(b, neg));
                if neg {
                    self.release(x, y)
                } else {
                    self.until(x, y)
                }
            }
            FKind::Release(a, b) => {
                let (x, y) = (self.norm(a, neg), self.norm(b, neg));
                if neg {
                    self.until(x, y)
                } else {
                    self.release(x, y)
                }
            }
        }
    }
}

/// If `f` (negated when `neg`) is a release `p R q`, its right side `q`
/// with the polarity to normalise it in.
fn release_parts(f: &Formula, neg: bool) -> Option<(&Formula, bool)> {
    match &f.kind {
        FKind::Release(_, q) if !neg => Some((q, false)),
        FKind::Until(_, q) if neg => Some((q, true)),
        FKind::Not(inner) => release_parts(inner, !neg),
        _ => None,
    }
}

/// Normalises a checked formula over the given propositions.
pub fn normalize(f: &Formula, aps: &[&str]) -> (Arena, Fid) {
    let mut arena = Arena::new(aps);
    let id = arena.normalize(f);
    (arena, id)
}
