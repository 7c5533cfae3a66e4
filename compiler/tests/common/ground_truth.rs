//! V* on a finite deterministic system computed without the DVG: by
//! thresholding and LTL model checking. For NNF formulas with min/max
//! robustness, `ρ[φ](ξ) ≥ λ` iff ξ satisfies φ with every literal read as
//! "its value ≥ λ"; so `V*(x)` is the largest literal value λ for which
//! some infinite path from x satisfies the thresholded formula. That is
//! decided on the product of the system with a tableau (obligation sets
//! expanded one step, untils postponed are "pending"): a run exists iff a
//! reachable strongly connected component has an internal edge and, for
//! every until, an internal edge on which it is not pending.

use std::collections::{BTreeSet, HashMap};

use dvgc::spec::{FKind, Formula};

#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
enum G {
    Const(bool),
    Lit(usize, bool),
    And(usize, usize),
    Or(usize, usize),
    X(usize),
    U(usize, usize),
    R(usize, usize),
}

struct Forms {
    nodes: Vec<G>,
    ids: HashMap<G, usize>,
}

impl Forms {
    /// Interns `g` after folding the constants out of it by the textbook
    /// identities (`false & x = false`, `a U false = false`,
    /// `true R b = b`, …). Without this, a random formula such as
    /// `G (!true U (b & false)) & …`, false as a whole, makes the tableau
    /// expand every obligation set of its other conjuncts (24 GiB on one
    /// drawn case).
    fn add(&mut self, g: G) -> usize {
        let constant = |i: usize| match self.nodes[i] {
            G::Const(c) => Some(c),
            _ => None,
        };
        let folded = match g {
            G::And(x, y) | G::Or(x, y) => {
                let absorbing = matches!(g, G::Or(..));
                match (constant(x), constant(y)) {
                    (Some(c), _) if c == absorbing => Some(x),
                    (_, Some(c)) if c == absorbing => Some(y),
                    (Some(_), _) => Some(y),
                    (_, Some(_)) => Some(x),
                    _ if x == y => Some(x),
                    _ => None,
                }
            }
            G::X(x) => constant(x).map(|_| x),
            // `a U c = c` and `a R c = c` for a constant c.
            G::U(_, y) | G::R(_, y) if constant(y).is_some() => Some(y),
            G::U(x, y) if constant(x) == Some(false) => Some(y),
            G::R(x, y) if constant(x) == Some(true) => Some(y),
            _ => None,
        };
        if let Some(i) = folded {
            return i;
        }
        if let Some(&i) = self.ids.get(&g) {
            return i;
        }
        self.nodes.push(g.clone());
        self.ids.insert(g, self.nodes.len() - 1);
        self.nodes.len() - 1
    }

    /// Negation normal form with U and R, from the definitions.
    fn nnf(&mut self, f: &Formula, neg: bool, aps: &[&str]) -> usize {
        let (tt, ff) = (G::Const(!neg), G::Const(neg));
        match &f.kind {
            FKind::True => self.add(tt),
            FKind::False => self.add(ff),
            FKind::Ap(n) => {
                let i = aps
                    .iter()
                    .position(|a| a == n)
                    .expect("declared proposition");
                self.add(G::Lit(i, neg))
            }
            FKind::Not(a) => self.nnf(a, !neg, aps),
            FKind::And(a, b) | FKind::Or(a, b) => {
                let (x, y) = (self.nnf(a, neg, aps), self.nnf(b, neg, aps));
                let and = matches!(f.kind, FKind::And(..)) != neg;
                self.add(if and { G::And(x, y) } else { G::Or(x, y) })
            }
            FKind::Implies(a, b) => {
                let (x, y) = (self.nnf(a, !neg, aps), self.nnf(b, neg, aps));
                self.add(if neg { G::And(x, y) } else { G::Or(x, y) })
            }
            FKind::Iff(a, b) => {
                let imp1 = Formula::new(FKind::Implies(a.clone(), b.clone()));
                let imp2 = Formula::new(FKind::Implies(b.clone(), a.clone()));
                let both = Formula::new(FKind::And(Box::new(imp1), Box::new(imp2)));
                self.nnf(&both, neg, aps)
            }
            FKind::Next(a) => {
                let x = self.nnf(a, neg, aps);
                self.add(G::X(x))
            }
            FKind::Eventually(a) | FKind::Always(a) => {
                let x = self.nnf(a, neg, aps);
                let is_f = matches!(f.kind, FKind::Eventually(_)) != neg;
                if is_f {
                    let t = self.add(G::Const(true));
                    self.add(G::U(t, x))
                } else {
                    let fl = self.add(G::Const(false));
                    self.add(G::R(fl, x))
                }
            }
            FKind::Until(a, b) | FKind::Release(a, b) => {
                let (x, y) = (self.nnf(a, neg, aps), self.nnf(b, neg, aps));
                let until = matches!(f.kind, FKind::Until(..)) != neg;
                self.add(if until { G::U(x, y) } else { G::R(x, y) })
            }
        }
    }
}

impl Forms {
    /// Whether expanding `f` splits the branch in two.
    fn branches(&self, f: usize) -> bool {
        matches!(self.nodes[f], G::Or(..) | G::U(..) | G::R(..))
    }
}

type Obligations = Vec<usize>;
/// One-step expansions: next obligations and the untils left pending.
type Expansions = Vec<(Obligations, BTreeSet<usize>)>;

struct Checker<'a> {
    forms: &'a Forms,
    succ: &'a [[u32; 5]],
    /// `lit_value[ap][state]`
    ap_values: &'a [Vec<f64>],
}

impl Checker<'_> {
    fn holds_lit(&self, g: &G, s: usize, lambda: f64) -> bool {
        match g {
            G::Const(true) => 1.0 >= lambda,
            G::Const(false) => -1.0 >= lambda,
            G::Lit(ap, neg) => {
                let v = self.ap_values[*ap][s];
                (if *neg { -v } else { v }) >= lambda
            }
            _ => unreachable!(),
        }
    }

    /// One-step expansions of `obl` at state s: (next obligations, pending untils).
    fn expand(&self, obl: &[usize], s: usize, lambda: f64) -> Expansions {
        let mut out = BTreeSet::new();
        let mut stack = vec![(
            obl.to_vec(),
            BTreeSet::new(),
            BTreeSet::new(),
            BTreeSet::new(),
        )];
        while let Some((mut todo, mut done, mut next, pending)) = stack.pop() {
            let mut alive = true;
            // Conjuncts before choices: a literal that fails kills the
            // branch before its disjunctions are split 2^k ways.
            while let Some(k) = todo
                .iter()
                .rposition(|&f| !self.forms.branches(f))
                .or(todo.len().checked_sub(1))
            {
                let f = todo.swap_remove(k);
                if !done.insert(f) {
                    continue;
                }
                match &self.forms.nodes[f] {
                    g @ (G::Const(_) | G::Lit(..)) => {
                        if !self.holds_lit(g, s, lambda) {
                            alive = false;
                            break;
                        }
                    }
                    G::And(a, b) => {
                        todo.push(*a);
                        todo.push(*b);
                    }
                    G::Or(a, b) => {
                        let mut other = todo.clone();
                        other.push(*b);
                        stack.push((other, done.clone(), next.clone(), pending.clone()));
                        todo.push(*a);
                    }
                    G::X(a) => {
                        next.insert(*a);
                    }
                    G::U(a, b) => {
                        // postpone: a now, the until next, pending
                        let mut other = todo.clone();
                        other.push(*a);
                        let mut n2 = next.clone();
                        n2.insert(f);
                        let mut p2 = pending.clone();
                        p2.insert(f);
                        stack.push((other, done.clone(), n2, p2));
                        // fulfil: b now
                        todo.push(*b);
                    }
                    G::R(a, b) => {
                        // keep: b now, the release next
                        let mut other = todo.clone();
                        other.push(*b);
                        let mut n2 = next.clone();
                        n2.insert(f);
                        stack.push((other, done.clone(), n2, pending.clone()));
                        // release: a and b now
                        todo.push(*a);
                        todo.push(*b);
                    }
                }
            }
            if alive {
                out.insert((next.into_iter().collect(), pending));
            }
        }
        // Branches that end in the same obligations are one edge.
        out.into_iter().collect()
    }

    /// For each state, whether some path from it satisfies `root` at λ.
    fn satisfiable(&self, root: usize, lambda: f64, untils: &[usize]) -> Vec<bool> {
        let n = self.succ.len();
        let mut index: HashMap<(usize, Obligations), usize> = HashMap::new();
        let mut nodes: Vec<(usize, Obligations)> = Vec::new();
        let mut edges: Vec<Vec<(usize, BTreeSet<usize>)>> = Vec::new();
        let mut expansions: HashMap<(usize, Obligations), Expansions> = HashMap::new();
        let mut queue = Vec::new();
        let mut intern = |key: (usize, Obligations),
                          nodes: &mut Vec<_>,
                          edges: &mut Vec<Vec<_>>,
                          queue: &mut Vec<usize>|
         -> usize {
            if let Some(&i) = index.get(&key) {
                return i;
            }
            nodes.push(key.clone());
            edges.push(Vec::new());
            index.insert(key, nodes.len() - 1);
            queue.push(nodes.len() - 1);
            nodes.len() - 1
        };
        let starts: Vec<usize> = (0..n)
            .map(|s| intern((s, vec![root]), &mut nodes, &mut edges, &mut queue))
            .collect();
        while let Some(i) = queue.pop() {
            let (s, obl) = nodes[i].clone();
            let exps = expansions
                .entry((s, obl.clone()))
                .or_insert_with(|| self.expand(&obl, s, lambda))
                .clone();
            for (next, pending) in exps {
                for &t in &self.succ[s] {
                    let j = intern(
                        (t as usize, next.clone()),
                        &mut nodes,
                        &mut edges,
                        &mut queue,
                    );
                    edges[i].push((j, pending.clone()));
                }
            }
        }
        let comp = tarjan(&edges);
        let n_comp = comp.iter().copied().max().map_or(0, |m| m + 1);
        let mut has_edge = vec![false; n_comp];
        let mut satisfied: Vec<BTreeSet<usize>> = vec![BTreeSet::new(); n_comp];
        for (i, es) in edges.iter().enumerate() {
            for (j, pending) in es {
                if comp[i] == comp[*j] {
                    has_edge[comp[i]] = true;
                    for &u in untils {
                        if !pending.contains(&u) {
                            satisfied[comp[i]].insert(u);
                        }
                    }
                }
            }
        }
        let accepting: Vec<bool> = (0..n_comp)
            .map(|c| has_edge[c] && satisfied[c].len() == untils.len())
            .collect();
        // Backward reachability from accepting components.
        let mut good: Vec<bool> = comp.iter().map(|&c| accepting[c]).collect();
        let mut changed = true;
        while changed {
            changed = false;
            for i in 0..nodes.len() {
                if !good[i] && edges[i].iter().any(|(j, _)| good[*j]) {
                    good[i] = true;
                    changed = true;
                }
            }
        }
        starts.iter().map(|&i| good[i]).collect()
    }
}

/// Strongly connected components (iterative Tarjan); component index per node.
fn tarjan(edges: &[Vec<(usize, BTreeSet<usize>)>]) -> Vec<usize> {
    let n = edges.len();
    let (mut index, mut low, mut comp) = (vec![usize::MAX; n], vec![0; n], vec![usize::MAX; n]);
    let (mut on_stack, mut stack, mut next_index, mut n_comp) = (vec![false; n], Vec::new(), 0, 0);
    for root in 0..n {
        if index[root] != usize::MAX {
            continue;
        }
        let mut call: Vec<(usize, usize)> = vec![(root, 0)];
        index[root] = next_index;
        low[root] = next_index;
        next_index += 1;
        stack.push(root);
        on_stack[root] = true;
        while let Some(&mut (v, ref mut k)) = call.last_mut() {
            if *k < edges[v].len() {
                let w = edges[v][*k].0;
                *k += 1;
                if index[w] == usize::MAX {
                    index[w] = next_index;
                    low[w] = next_index;
                    next_index += 1;
                    stack.push(w);
                    on_stack[w] = true;
                    call.push((w, 0));
                } else if on_stack[w] {
                    low[v] = low[v].min(index[w]);
                }
            } else {
                call.pop();
                if let Some(&(parent, _)) = call.last() {
                    low[parent] = low[parent].min(low[v]);
                }
                if low[v] == index[v] {
                    while let Some(w) = stack.pop() {
                        on_stack[w] = false;
                        comp[w] = n_comp;
                        if w == v {
                            break;
                        }
                    }
                    n_comp += 1;
                }
            }
        }
    }
    comp
}

/// V*(x) at every state of a deterministic system with 5 actions.
pub fn optimal_values(
    f: &Formula,
    aps: &[&str],
    succ: &[[u32; 5]],
    ap_values: &[Vec<f64>],
) -> Vec<f64> {
    let mut forms = Forms {
        nodes: Vec::new(),
        ids: HashMap::new(),
    };
    let root = forms.nnf(f, false, aps);
    let untils: Vec<usize> = (0..forms.nodes.len())
        .filter(|&i| matches!(forms.nodes[i], G::U(..)))
        .collect();
    let mut lambdas: Vec<f64> = ap_values
        .iter()
        .flat_map(|v| v.iter().flat_map(|&x| [x, -x]))
        .chain([1.0, -1.0])
        .collect();
    lambdas.sort_by(|a, b| b.total_cmp(a));
    lambdas.dedup();
    let checker = Checker {
        forms: &forms,
        succ,
        ap_values,
    };
    let n = succ.len();
    let mut value = vec![f64::NAN; n];
    let mut open = n;
    for &lambda in &lambdas {
        // Where every literal and `false` hold, every NNF formula holds on
        // every path (it is monotone in its literals): no product needed.
        // At the lowest λ, `c & !c` holds too, and the product of a
        // formula's every obligation set is what would be built (14.8 M
        // edges on one drawn case).
        let everything_holds = lambda <= -1.0
            && ap_values
                .iter()
                .flatten()
                .all(|&v| v >= lambda && -v >= lambda);
        let sat = if everything_holds {
            vec![true; n]
        } else {
            checker.satisfiable(root, lambda, &untils)
        };
        for s in 0..n {
            if value[s].is_nan() && sat[s] {
                value[s] = lambda;
                open -= 1;
            }
        }
        if open == 0 {
            break;
        }
    }
    value
}
