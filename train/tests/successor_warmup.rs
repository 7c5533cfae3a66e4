//! `successor_warmup`: while it lasts, the Values a node's reach part
//! reads are floored at a level falling from +1 to −1.

use dvg_train::task::{Floored, Reader, Task};

/// The schedule by hand: W = 1000 steps, floor `1 − 2·s/W`.
#[test]
fn the_floor_falls_from_one_to_minus_one_then_is_gone() {
    let cfg = dvg_train::Config {
        successor_warmup: Some(1000),
        ..dvg_train::Config::default()
    };
    assert_eq!(cfg.successor_floor(0), Some(1.0));
    assert_eq!(cfg.successor_floor(250), Some(0.5));
    assert_eq!(cfg.successor_floor(500), Some(0.0));
    assert_eq!(cfg.successor_floor(750), Some(-0.5));
    assert_eq!(cfg.successor_floor(1000), None);
    assert_eq!(cfg.successor_floor(5000), None);
    assert_eq!(dvg_train::Config::default().successor_floor(0), None);
}

/// Propositions from a fixed signal vector, every node's Value −1 (a
/// chain whose successors have learned nothing yet).
struct Unlearned<'a> {
    task: &'a Task,
    signals: &'a [f32],
}

impl Reader for Unlearned<'_> {
    fn prop(&self, p: usize, _: usize) -> f32 {
        dvg_runtime::vm::run(&self.task.props[p], self.signals)
    }
    fn value(&self, _: usize, _: usize) -> f32 {
        -1.0
    }
}

/// `F(a & F b)`: the root's reach is `a ∧ V[F b]`. With `a` = 0.3 and the
/// successor unlearned (−1), by hand: as written min(0.3, −1) = −1; with
/// the floor at +1 it is `a` = 0.3, at 0 it is min(0.3, 0) = 0; with `a`
/// = −0.4 and the floor at 0, −0.4 (the node still sees which way its own
/// target lies).
#[test]
fn a_floored_successor_leaves_the_nodes_own_target() {
    let text = "env double_int { agents = 1, targets = 1 }\nap a = agent0.pos[0]\nap b = agent0.pos[1]\nspec F(a & F b)\n";
    let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("chain.tl", text)).unwrap();
    let task = Task::new(&spec, &dvg).unwrap();
    let root = &task.nodes[dvg.root.index()];
    let reach = root.reach.as_ref().expect("the root reaches");
    let mut sig = vec![0.0f32; task.dim];
    sig[0] = 0.3;
    let plain = Unlearned {
        task: &task,
        signals: &sig,
    };
    let at = |floor: f32, r: &dyn Reader| {
        let floored = Floored {
            inner: r,
            nodes: &task.nodes,
            floor,
        };
        reach.eval(&floored, 0)
    };
    assert_eq!(reach.eval(&plain, 0), -1.0);
    assert!((at(1.0, &plain) - 0.3).abs() < 1e-6);
    assert_eq!(at(0.0, &plain), 0.0);
    sig[0] = -0.4;
    let plain = Unlearned {
        task: &task,
        signals: &sig,
    };
    assert!((at(0.0, &plain) + 0.4).abs() < 1e-6);
}

/// `F(a & G b)`: the root's reach is `a ∧ V[G b]`, and `G b` is an Avoid
/// node, whose Value the floor leaves alone: with `a` = 0.3 and every
/// Value −1, by hand min(0.3, −1) = −1 at any floor (a floored guard
/// would score the target as 0.3: reach `a`, then crash for free).
#[test]
fn an_avoid_nodes_value_is_never_floored() {
    let text = "env double_int { agents = 1, targets = 1 }\nap a = agent0.pos[0]\nap b = agent0.pos[1]\nspec F(a & G b)\n";
    let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("guarded.tl", text)).unwrap();
    let task = Task::new(&spec, &dvg).unwrap();
    let reach = task.nodes[dvg.root.index()]
        .reach
        .as_ref()
        .expect("the root reaches");
    let mut sig = vec![0.0f32; task.dim];
    sig[0] = 0.3;
    let plain = Unlearned {
        task: &task,
        signals: &sig,
    };
    for floor in [1.0, 0.0, -0.5] {
        let floored = Floored {
            inner: &plain,
            nodes: &task.nodes,
            floor,
        };
        assert_eq!(reach.eval(&floored, 0), -1.0, "floor {floor}");
    }
}

/// Only VDPPO has nodes: the baselines refuse the setting, and a warm-up
/// of no steps is refused with its name.
#[test]
fn the_baselines_and_an_empty_warmup_are_refused() {
    let with = |algo, steps| dvg_train::Config {
        algo,
        successor_warmup: Some(steps),
        ..dvg_train::Config::default()
    };
    let refusal = |cfg: dvg_train::Config| cfg.check().unwrap_err().to_string();
    assert!(refusal(with(dvg_train::Algo::Ppo, 1000)).contains("successor_warmup"));
    assert!(refusal(with(dvg_train::Algo::Vdppo, 0)).contains("successor_warmup"));
    assert!(with(dvg_train::Algo::Vdppo, 1000).check().is_ok());
}
