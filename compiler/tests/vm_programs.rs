//! Proposition programs (the runtime's stack VM) against the compiler's own
//! expression evaluator, on random states of the double integrator; and
//! the static stack check on hand-made programs.

use dvg_runtime::vm::{self, ProgramError};
use dvgc::blob::props::{ap_program, formula_program, StateLayout};
use dvgc::quant::SplitMix64;
use dvgc::spec::eval::{predicate, Signals, Val};
use dvgc::Source;

struct LayoutSignals<'a> {
    layout: &'a StateLayout,
    state: &'a [f32],
}

impl Signals for LayoutSignals<'_> {
    fn signal(&self, name: &str) -> Option<Val> {
        let (_, at, n) = self.layout.signals.iter().find(|s| s.0 == name)?;
        let vals: Vec<f64> = self.state[*at..at + n]
            .iter()
            .map(|&x| f64::from(x))
            .collect();
        Some(if *n == 1 {
            Val::Scalar(vals[0])
        } else {
            Val::Vector(vals)
        })
    }
    fn call(&self, _: &str, _: &str) -> Option<f64> {
        None
    }
}

const SPEC: &str = "env double_int { agents = 2, targets = 3 }
ap near = 1 - dist(agent0.pos, target1.center) / 2
ap fast = norm(agent1.vel) - 0.5
ap apart = clip(agent0.distance_to_agent1 - 0.4, -1, 1) * 3
ap mixed = max(abs(agent0.pos[0]) - 1, sqrt(agent1.pos[1] * agent1.pos[1]) / 4, -agent0.vel[1])
ap goal = sparse(target2)
ap low = min(agent0.pos) + 0.25
spec F (near & !fast) & G (apart | goal) & F (mixed & low)
";

#[test]
fn programs_equal_the_evaluator() {
    let (spec, dvg) = dvgc::spec_to_dvg(&Source::new("vm.tl", SPEC)).unwrap();
    let layout = StateLayout::of(&spec.env.schema);
    let flat = dvg.lower().unwrap();
    let mut rng = SplitMix64(11);
    for _ in 0..2000 {
        let state: Vec<f32> = (0..layout.dim).map(|_| rng.symmetric() * 3.0).collect();
        let sig = LayoutSignals {
            layout: &layout,
            state: &state,
        };
        for ap in &spec.aps {
            let code = ap_program(ap, &layout).unwrap();
            let want = predicate(&ap.expr, &sig);
            let got = vm::run(&code, &state);
            assert!(
                (f64::from(got) - want).abs() < 1e-5,
                "{}: vm {got} vs {want}",
                ap.name
            );
        }
        for &f in &flat.props {
            let code = formula_program(&dvg.arena, f, &spec.aps, &layout).unwrap();
            let ap_val = |i: usize| predicate(&spec.aps[i].expr, &sig);
            let want = eval_pp(&dvg.arena, f, &ap_val);
            let got = vm::run(&code, &state);
            assert!(
                (f64::from(got) - want).abs() < 1e-5,
                "{}: vm {got} vs {want}",
                dvg.arena.print(f)
            );
        }
    }
}

fn eval_pp(arena: &dvgc::logic::Arena, f: dvgc::logic::Fid, ap: &dyn Fn(usize) -> f64) -> f64 {
    use dvgc::logic::Node;
    match arena.node(f) {
        Node::True => 1.0,
        Node::False => -1.0,
        Node::Lit { ap: a, neg } => {
            let v = ap(*a as usize);
            if *neg {
                -v
            } else {
                v
            }
        }
        Node::And(cs) => cs
            .iter()
            .map(|&c| eval_pp(arena, c, ap))
            .fold(1.0, f64::min),
        Node::Or(cs) => cs
            .iter()
            .map(|&c| eval_pp(arena, c, ap))
            .fold(-1.0, f64::max),
        _ => f64::NAN,
    }
}

#[test]
fn the_stack_check_rejects_bad_programs() {
    let c1 = [vm::CONST, 0, 0, 128, 63];
    assert_eq!(vm::check(&c1, 0), Ok(1));
    assert_eq!(vm::check(&[vm::ADD], 0), Err(ProgramError::Underflow(0)));
    assert_eq!(
        vm::check(&[vm::CONST, 0, 0], 0),
        Err(ProgramError::Truncated(0))
    );
    assert_eq!(vm::check(&[0x77], 0), Err(ProgramError::BadOpcode(0)));
    assert_eq!(
        vm::check(&[vm::LOAD, 5, 0], 5),
        Err(ProgramError::StateIndex(0))
    );
    let two: Vec<u8> = c1.iter().chain(&c1).copied().collect();
    assert_eq!(vm::check(&two, 0), Err(ProgramError::Result));
    let deep: Vec<u8> = std::iter::repeat_n(c1, 17).flatten().collect();
    assert_eq!(vm::check(&deep, 0), Err(ProgramError::Overflow(80)));
    // Unchecked garbage runs to -1, never panics.
    for seed in 0..2000u64 {
        let mut rng = SplitMix64(seed);
        let prog: Vec<u8> = (0..(seed % 40))
            .map(|_| (rng.next_u64() % 18) as u8)
            .collect();
        let v = vm::run(&prog, &[0.5, -0.25]);
        assert!((-1.0..=1.0).contains(&v), "{prog:?} gave {v}");
    }
}

#[test]
fn a_proposition_too_deep_for_the_stack_is_refused() {
    // Nested right-leaning sums need one slot per level.
    let mut e = String::from("oob");
    for _ in 0..20 {
        e = format!("(oob + {e})");
    }
    let text = format!("env double_int {{}}\nap deep = {e}\nspec F deep\n");
    let (spec, _) = dvgc::spec_to_dvg(&Source::new("d.tl", text)).unwrap();
    let layout = StateLayout::of(&spec.env.schema);
    let err = ap_program(&spec.aps[0], &layout).unwrap_err();
    assert!(err.to_string().contains("stack"), "{err}");
}
