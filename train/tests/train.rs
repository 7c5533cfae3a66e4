//! Training pieces against independent ground truth: Bellman λ-returns
//! against sequences computed by hand, the MLP's gradient against finite
//! differences, its forward pass against the compiler's float reference,
//! the tanh approximation against `f32::tanh`, the simulator's signals
//! against the spec's evaluator, and a small training run that must learn.

use dvg_train::mlp::{tanh, AdamW, AdamWConfig, Mlp, FORWARD_TOLERANCE};
use dvg_train::ppo::{bellman_targets, reward_targets, End, LoopOperator, Sequence};
use dvgc::dvg::NodeKind;

fn close(a: &[f32], b: &[f32], tol: f32) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

#[test]
fn avoid_targets_by_hand() {
    // γ = 0.5, λ = 0.5, three steps, no end; v = critic at x_0..x_3.
    let (g, l) = (0.5f32, 0.5f32);
    let q = [0.8, -0.2, 0.6];
    let v = [0.1, 0.3, 0.5, 0.7];
    let ends = [End::No; 3];
    let got = bellman_targets(
        &Sequence {
            kind: NodeKind::Avoid,
            r: &[0.0; 3],
            q: &q,
            v: &v,
            vnext: &[0.0; 3],
            end: &ends,
            last: &[0.0; 3],
        },
        g,
        l,
        LoopOperator::Paper,
    );
    // t=2: y = v3 = 0.7; G2 = 0.5·0.6 + 0.5·min(0.6, 0.7) = 0.6.
    // t=1: y = 0.5·v2 + 0.5·G2 = 0.55; G1 = 0.5·(−0.2) + 0.5·min(−0.2, 0.55) = −0.2.
    // t=0: y = 0.5·v1 + 0.5·G1 = 0.05; G0 = 0.5·0.8 + 0.5·min(0.8, 0.05) = 0.425.
    assert!(close(&got, &[0.425, -0.2, 0.6], 1e-6), "{got:?}");
}

#[test]
fn reach_avoid_targets_by_hand_with_done_and_truncation() {
    let (g, l) = (0.9f32, 0.8f32);
    let r = [-0.5, 0.2, -0.9, -0.3];
    let q = [0.4, 0.9, 0.1, 1.0];
    let v = [0.0, 0.5, -0.2, 0.3, 0.6];
    // Transition 1 ends in a crash (terminal Value −1 after it); transition
    // 3 is truncated (critic 0.25 at the final state).
    let ends = [End::No, End::Done, End::No, End::Truncated];
    let last = [0.0, -1.0, 0.0, 0.25];
    let got = bellman_targets(
        &Sequence {
            kind: NodeKind::ReachAvoid,
            r: &r,
            q: &q,
            v: &v,
            vnext: &[0.0; 4],
            end: &ends,
            last: &last,
        },
        g,
        l,
        LoopOperator::Paper,
    );
    let ra = |r: f32, q: f32, y: f32| (1.0 - g) * r + g * r.max(q.min(y));
    let g3 = ra(-0.3, 1.0, 0.25);
    let g2 = ra(-0.9, 0.1, (1.0 - l) * 0.3 + l * g3);
    let g1 = ra(0.2, 0.9, -1.0);
    let g0 = ra(-0.5, 0.4, (1.0 - l) * 0.5 + l * g1);
    // By hand: g3 = −0.03 + 0.9·max(−0.3, 0.25) = 0.195;
    // g2 = −0.09 + 0.9·max(−0.9, min(0.1, 0.216)) = −0.0;
    // g1 = 0.02 + 0.9·max(0.2, −1) = 0.2; g0 = −0.05 + 0.9·0.26 = 0.184.
    assert!(close(&[g0, g1, g2, g3], &[0.184, 0.2, 0.0, 0.195], 1e-6));
    assert!(close(&got, &[g0, g1, g2, g3], 1e-6), "{got:?}");
}

#[test]
fn loop_targets_by_hand() {
    let (g, l) = (0.9f32, 1.0f32);
    let r = [1.0, -1.0];
    let q = [0.5, 0.7];
    let vnext = [0.3, 0.8];
    let v = [0.0, 0.0, 0.4];
    let ends = [End::No, End::No];
    let got = bellman_targets(
        &Sequence {
            kind: NodeKind::ReachAvoidLoop,
            r: &r,
            q: &q,
            v: &v,
            vnext: &vnext,
            end: &ends,
            last: &[0.0; 2],
        },
        g,
        l,
        LoopOperator::Paper,
    );
    // t=1: y = 0.4; G1 = 0.1·min(−1, 0.7) + 0.9·min(0.7, max(min(−1, 0.8), 0.4)) = −0.1 + 0.36 = 0.26.
    // t=0 (λ = 1): y = G1 = 0.26; G0 = 0.1·0.5 + 0.9·min(0.5, max(min(1, 0.3), 0.26)) = 0.05 + 0.27 = 0.32.
    assert!(close(&got, &[0.32, 0.26], 1e-6), "{got:?}");
}

/// The transition-paid loop operator by hand: a step that waits, one
/// that moves on at the target, and a crash (terminal Value −1), which
/// costs more than waiting at `c = 0.5`.
#[test]
fn transition_loop_targets_by_hand() {
    let (g, l) = (0.9f32, 1.0f32);
    let op = LoopOperator::Transition {
        gamma: 0.5,
        wait: 0.5,
    };
    let r = [-0.2, 1.0, -0.4];
    let q = [1.0, 0.6, 1.0];
    let vnext = [0.1, 0.8, 0.0];
    let v = [0.0, 0.0, 0.0, 0.3];
    let ends = [End::No, End::No, End::Done];
    let got = bellman_targets(
        &Sequence {
            kind: NodeKind::ReachAvoidLoop,
            r: &r,
            q: &q,
            v: &v,
            vnext: &vnext,
            end: &ends,
            last: &[0.0, 0.0, -1.0],
        },
        g,
        l,
        op,
    );
    // t=2 (crash, y = −1): move on min(−0.4, 0.5·−0.4 + 0.5·0) = −0.4,
    //   wait −0.1·0.5 + 0.9·−1 = −0.95; G2 = min(1, −0.4) = −0.4.
    // t=1 (at the target, y = G2): move on min(1, 0.5 + 0.4) = 0.9,
    //   wait −0.05 − 0.36 = −0.41; G1 = min(0.6, 0.9) = 0.6.
    // t=0 (y = G1): move on min(−0.2, −0.1 + 0.05) = −0.2, wait −0.05 +
    //   0.54 = 0.49; G0 = 0.49.
    assert!(close(&got, &[0.49, 0.6, -0.4], 1e-6), "{got:?}");
}

#[test]
fn reward_targets_by_hand() {
    let got = reward_targets(
        &[0.1, 0.0, 0.5],
        &[0.0, 0.2, 0.4, 0.9],
        &[End::No, End::Done, End::No],
        &[0.0, 0.0, 0.0],
        0.5,
        0.5,
    );
    // t=2: 0.5 + 0.5·0.9 = 0.95; t=1 (done): 0.0 + 0 = 0.0;
    // t=0: 0.1 + 0.5·(0.5·0.2 + 0.5·0.0) = 0.15.
    assert!(close(&got, &[0.15, 0.0, 0.95], 1e-6), "{got:?}");
}

#[test]
fn tanh_approximation_is_within_5e7() {
    let mut worst = 0.0f32;
    for k in -200_000..=200_000 {
        let x = k as f32 * 5e-5;
        worst = worst.max((tanh(x) - x.tanh()).abs());
    }
    for x in [-1e9f32, -20.0, 20.0, 1e9] {
        worst = worst.max((tanh(x) - x.tanh()).abs());
    }
    assert!(worst < 5e-7, "worst error {worst}");
}

#[test]
fn gradient_matches_finite_differences() {
    let net = Mlp::new(&[5, 7, 6, 3], 1.0, 3);
    let rows = 4;
    let x: Vec<f32> = (0..rows * 5)
        .map(|k| ((k * 37 % 11) as f32 - 5.0) * 0.3)
        .collect();
    let c: Vec<f32> = (0..rows * 3)
        .map(|k| ((k * 13 % 7) as f32 - 3.0) * 0.5)
        .collect();
    // L = Σ c ⊙ y, so dL/dy = c.
    let loss = |m: &Mlp| -> f64 {
        let t = m.forward(&x, rows);
        t.output()
            .iter()
            .zip(&c)
            .map(|(y, c)| f64::from(*y) * f64::from(*c))
            .sum()
    };
    let grad = net.backward(&net.forward(&x, rows), &c);
    let eps = 1e-2f32;
    let mut checked = 0;
    for p in (0..net.params.len()).step_by(2) {
        let mut plus = net.clone();
        plus.params[p] += eps;
        let mut minus = net.clone();
        minus.params[p] -= eps;
        let fd = (loss(&plus) - loss(&minus)) / (2.0 * f64::from(eps));
        let g = f64::from(grad[p]);
        assert!(
            (fd - g).abs() <= 2e-3 + 1e-2 * fd.abs(),
            "parameter {p}: backward {g}, finite difference {fd}"
        );
        checked += 1;
    }
    assert!(checked > 50);
    // The gradient with respect to the inputs (what PPO-LSTM's trunk
    // receives from its heads), against the same finite differences.
    let (same, dx) = net.backward_with_input(&net.forward(&x, rows), &c);
    assert_eq!(same, grad);
    for k in 0..x.len() {
        let loss_at = |d: f32| {
            let mut xx = x.clone();
            xx[k] += d;
            let t = net.forward(&xx, rows);
            t.output()
                .iter()
                .zip(&c)
                .map(|(y, c)| f64::from(*y) * f64::from(*c))
                .sum::<f64>()
        };
        let fd = (loss_at(eps) - loss_at(-eps)) / (2.0 * f64::from(eps));
        let g = f64::from(dx[k]);
        assert!(
            (fd - g).abs() <= 2e-3 + 1e-2 * fd.abs(),
            "input {k}: backward {g}, finite difference {fd}"
        );
    }
    // A planted error in the backward pass is caught by the same check.
    let mut wrong = grad.clone();
    wrong[0] += 0.05;
    let mut plus = net.clone();
    plus.params[0] += eps;
    let mut minus = net.clone();
    minus.params[0] -= eps;
    let fd = (loss(&plus) - loss(&minus)) / (2.0 * f64::from(eps));
    assert!((fd - f64::from(wrong[0])).abs() > 2e-3 + 1e-2 * fd.abs());
}

#[test]
fn forward_matches_the_float_reference() {
    let net = Mlp::new(&[40, 128, 128, 18], 1.0, 11);
    let rows = 64;
    let x: Vec<f32> = (0..rows * 40)
        .map(|k| ((k * 7919 % 2001) as f32 / 100.0) - 10.0)
        .collect();
    let ours = net.forward_par(&x, rows, 2);
    let reference = net.to_float();
    let mut worst = 0.0f32;
    let mut worst_row = 0.0f32;
    for r in 0..rows {
        let y = reference.forward(&x[r * 40..][..40]);
        for (a, b) in y.iter().zip(&ours[r * 18..][..18]) {
            worst = worst.max((a - b).abs());
        }
        // One state at a time (evaluation's path, row by row).
        let one = net.forward_row(&x[r * 40..][..40]);
        assert_eq!(one.len(), 18);
        for (a, b) in y.iter().zip(&one) {
            worst_row = worst_row.max((a - b).abs());
        }
    }
    assert!(worst <= FORWARD_TOLERANCE, "worst difference {worst}");
    assert!(
        worst_row <= FORWARD_TOLERANCE,
        "worst difference one row at a time {worst_row}"
    );
}

#[test]
fn adamw_minimises_a_quadratic() {
    let mut p = vec![3.0f32, -2.0];
    let mut opt = AdamW::new(
        2,
        AdamWConfig {
            lr: 0.05,
            max_grad_norm: 10.0,
            ..AdamWConfig::default()
        },
    );
    for _ in 0..2000 {
        let g: Vec<f32> = p.iter().map(|x| 2.0 * (x - 1.0)).collect();
        opt.step(&mut p, &g);
    }
    assert!(p.iter().all(|x| (x - 1.0).abs() < 0.01), "{p:?}");
}

#[test]
fn folded_input_scales_equal_scaled_inputs() {
    let net = Mlp::new(&[6, 16, 16, 3], 1.0, 5);
    let scales = [0.2f32, 0.2, 1.0, 1.0, 0.5];
    let folded = net.fold_input_scales(&scales);
    let x = [3.0f32, -4.0, 0.5, -0.7, 2.0, 1.0];
    let mut scaled = x;
    for (v, s) in scaled.iter_mut().zip(&scales) {
        *v *= s;
    }
    let a = folded.forward(&x, 1);
    let b = net.forward(&scaled, 1);
    assert!(close(a.output(), b.output(), 1e-5));
    assert!(!close(net.forward(&x, 1).output(), b.output(), 1e-3));
}

/// One target on the double integrator, a small network and batch: the
/// trained policy, composed by the executive, must reach the target
/// without crashing from > 80 % of 256 initial conditions; the untrained
/// one must not; the checkpoint must survive JSON and its int8 blob must
/// fly about as well through the runtime.
#[test]
fn tiny_training_run_learns_one_target() {
    use dvg_train::eval::{evaluate, evaluate_int8, EVAL_SEED};
    use dvg_train::{train, Checkpoint, Config};
    use dvgc::gen::{spec_text, Family};
    let text = spec_text(Family::Breadth, 1).unwrap();
    let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("breadth 1", text)).unwrap();
    // The budget settings of bench/configs/budget_20m.toml on a smaller
    // network. Seeds 0, 1, 2 reach 97.7 %, 93.4 %, 97.7 % after these 2 M
    // steps (int8 blob 97.7 %, 95.7 %, 98.0 %); the test runs seed 0.
    let cfg = Config {
        seed: 0,
        steps: 2_000_000,
        envs: 256,
        epochs: 8,
        minibatches: 8,
        entropy: 0.003,
        gamma: 0.998,
        hidden: vec![64, 64],
        threads: 2,
        eval_every: 0,
        ..Config::default()
    };
    let untrained = train(
        &spec,
        &dvg,
        &Config {
            steps: 0,
            ..cfg.clone()
        },
        &mut (),
    )
    .unwrap();
    let before = evaluate(&spec, &dvg, &untrained.checkpoint, 256, EVAL_SEED, 2).unwrap();
    let trained = train(&spec, &dvg, &cfg, &mut ()).unwrap();
    let after = evaluate(&spec, &dvg, &trained.checkpoint, 256, EVAL_SEED, 2).unwrap();
    println!(
        "untrained {:.1} %, trained {:.1} % after {} env steps ({:.0} steps/s)",
        100.0 * before.success_rate,
        100.0 * after.success_rate,
        trained.checkpoint.env_steps,
        trained.env_steps_per_s
    );
    assert!(
        before.success_rate < 0.3,
        "untrained {}",
        before.success_rate
    );
    assert!(after.success_rate > 0.8, "trained {}", after.success_rate);
    let back = Checkpoint::from_json(&trained.checkpoint.to_json().unwrap(), &spec, &dvg).unwrap();
    assert_eq!(back.actor, trained.checkpoint.actor);
    assert_eq!(back.critic, trained.checkpoint.critic);
    let int8 = evaluate_int8(&spec, &dvg, &back, 256, EVAL_SEED, 2).unwrap();
    println!(
        "int8 blob through the runtime: {:.1} %",
        100.0 * int8.success_rate
    );
    assert!(int8.success_rate > 0.75, "int8 {}", int8.success_rate);
    // The quantised networks choose the float networks' actions on the
    // states the policy meets (initial states of the simulator, every
    // node): measured and printed; the flight-level check is the int8
    // success rate above.
    let policy = dvg_train::export(&spec, &dvg, &back).unwrap();
    let task_env = dvg_sim::double_int::DoubleInt::new(1, 1);
    let states = task_env.initial(2000, 77);
    let (mut same, mut total) = (0usize, 0usize);
    for e in 0..2000 {
        let mut x = vec![0.0f32; task_env.signal_dim() + dvg.nodes.len()];
        task_env.signals(&states, e, &mut x[..task_env.signal_dim()]);
        for n in 0..dvg.nodes.len() {
            let mut xn = x.clone();
            xn[task_env.signal_dim() + n] = 1.0;
            let (f, q) = (policy.actor.forward(&xn), policy.actor_q.forward(&xn));
            let am = |v: &[f32]| (0..v.len()).fold(0, |b, k| if v[k] > v[b] { k } else { b });
            same += usize::from(am(&f) == am(&q));
            total += 1;
        }
    }
    println!(
        "int8 vs float argmax on trained networks: {:.2} % of {total}",
        100.0 * same as f64 / total as f64
    );
    // A checkpoint of another spec is refused.
    let other = spec_text(Family::Breadth, 2).unwrap();
    let (spec2, dvg2) = dvgc::spec_to_dvg(&dvgc::Source::new("breadth 2", other)).unwrap();
    assert!(Checkpoint::from_json(&trained.checkpoint.to_json().unwrap(), &spec2, &dvg2).is_err());
}

/// The safety bound pairs a node with an Avoid node only when the Avoid
/// node's obligations are all the node's: every breadth-4 node reads the
/// one `G !oob & G !obstacles` node, which reads none; a spec where the
/// reach ends the obligation (`a U b`) gets no bound.
#[test]
fn safety_bound_pairs_nodes_with_their_avoid_obligations() {
    use dvg_train::task::Task;
    use dvgc::gen::{spec_text, Family};
    let text = spec_text(Family::Breadth, 4).unwrap();
    let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("breadth 4", text)).unwrap();
    let task = Task::new(&spec, &dvg).unwrap();
    let avoid: Vec<usize> = (0..task.nodes.len())
        .filter(|&k| task.nodes[k].kind == NodeKind::Avoid)
        .collect();
    assert_eq!(avoid.len(), 1);
    for (k, n) in task.nodes.iter().enumerate() {
        let want = (k != avoid[0]).then_some(avoid[0]);
        assert_eq!(n.safety, want, "node {k}");
    }
    let text = "env double_int { agents = 1, targets = 2 }\n\
                ap o = obstacles\nap b = target0\nap c = target1\nap oob = oob\n\
                spec (!o U b) & F c & G !oob\n";
    let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("until", text.to_string())).unwrap();
    let task = Task::new(&spec, &dvg).unwrap();
    let root = &task.nodes[task.root];
    let g = root.safety.expect("`G !oob` bounds the root");
    assert_eq!(task.nodes[g].kind, NodeKind::Avoid);
    // The Avoid node bounding the root holds `G !oob` only, never `!o`:
    // after b the root no longer needs it.
    for (k, n) in task.nodes.iter().enumerate() {
        if let Some(a) = n.safety {
            assert_ne!(a, k);
            assert_eq!(task.nodes[a].kind, NodeKind::Avoid);
        }
    }
}

/// The generated specs' dense propositions hold exactly where the
/// simulator's sparse predicates do (so success rates mean the same as
/// with sparse predicates), and the dense obstacle value grows with the
/// clearance kept, as its definition says.
#[test]
fn generated_dense_propositions_have_the_sparse_signs() {
    use dvg_sim::double_int::{obstacle_clearance, Batch};
    use dvgc::gen::{Family, OBSTACLE_SCALE};
    let g = Generated::new(Family::Breadth, 3);
    let (task, env) = (&g.task, &g.env);
    let offset = |name: &str| g.offset(name);
    let ap = |name: &str| g.ap(name);
    let mut rng = dvgc::quant::SplitMix64(77);
    let mut sig = vec![0.0f32; env.signal_dim()];
    let mut inside = 0;
    for k in 0..20_000 {
        // Every fourth point on a box edge, where the margin is 0.
        let (mut x, mut y) = (rng.symmetric() * 5.0, rng.symmetric() * 5.0);
        if k % 4 == 0 {
            let o = &dvg_sim::double_int::OBSTACLES[k / 4 % 5];
            (x, y) = (o.centre[0] + (o.r - 0.2) * o.r * o.lw, o.centre[1]);
        }
        let b = Batch {
            envs: 1,
            px: vec![x],
            py: vec![y],
            vx: vec![0.0],
            vy: vec![0.0],
        };
        env.signals(&b, 0, &mut sig);
        let obstacles = dvg_runtime::vm::run(&task.aps[ap("obstacles")], &sig);
        let sparse = sig[offset("obstacles")];
        assert_eq!(
            obstacles > 0.0,
            sparse > 0.0,
            "({x}, {y}): {obstacles} vs {sparse}"
        );
        let m = obstacle_clearance(x, y);
        if m >= 0.0 {
            let want = -0.1 - 0.9 * (m / OBSTACLE_SCALE).clamp(0.0, 1.0);
            assert!(
                (obstacles - want).abs() < 1e-5,
                "margin {m}: {obstacles} vs {want}"
            );
        } else {
            inside += 1;
            assert_eq!(obstacles, 1.0);
        }
        for j in 0..3 {
            let t = dvg_runtime::vm::run(&task.aps[ap(&format!("target{j}"))], &sig);
            assert_eq!(t > 0.0, sig[offset(&format!("target{j}"))] > 0.0);
        }
    }
    assert!(inside > 100, "the sample reaches inside the boxes");
}

/// `keep_best` returns the periodic evaluation's best checkpoint: scored
/// again on the validation initial conditions it has the curve's highest
/// success, and it is one of the checkpoints the evaluations saw.
#[test]
fn keep_best_returns_the_best_validated_checkpoint() {
    use dvg_train::eval::{evaluate, VALIDATION_SEED};
    use dvg_train::{train, Checkpoint, Config, Progress};
    use dvgc::gen::{spec_text, Family};
    struct Seen(Vec<Checkpoint>);
    impl Progress for Seen {
        fn iteration(&mut self, _: &dvg_train::CurvePoint, _: &[f64]) {}
        fn checkpoint(&mut self, ck: &Checkpoint) {
            self.0.push(ck.clone());
        }
    }
    let text = spec_text(Family::Breadth, 1).unwrap();
    let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("breadth 1", text)).unwrap();
    let cfg = Config {
        steps: 150_000,
        envs: 256,
        epochs: 4,
        minibatches: 4,
        hidden: vec![32, 32],
        threads: 2,
        eval_every: 50_000,
        eval_episodes: 16,
        keep_best: true,
        ..Config::default()
    };
    let mut seen = Seen(Vec::new());
    let trained = train(&spec, &dvg, &cfg, &mut seen).unwrap();
    let rates: Vec<f64> = trained
        .curve
        .iter()
        .filter_map(|p| p.success_rate)
        .collect();
    assert_eq!(rates.len(), seen.0.len());
    assert!(rates.len() >= 3, "{rates:?}");
    println!("validation success along training: {rates:?}");
    let best = rates.iter().copied().fold(f64::MIN, f64::max);
    // The run is chosen so that the last evaluation is not the best (else
    // returning the last checkpoint would pass too).
    assert!(rates.last().is_some_and(|&l| l < best), "{rates:?}");
    let again = evaluate(&spec, &dvg, &trained.checkpoint, 16, VALIDATION_SEED, 2).unwrap();
    assert_eq!(again.success_rate, best, "{rates:?}");
    assert!(seen.0.iter().any(|c| c.actor == trained.checkpoint.actor));
    let bad = Config {
        eval_every: 0,
        ..cfg
    };
    assert!(train(&spec, &dvg, &bad, &mut ()).is_err());
}

/// A short run on breadth 2 (it has a safety node every other node can be
/// bounded by), with the settings `vary` sets; one thread, so bit-for-bit
/// repeatable.
fn tiny_breadth2_run(vary: impl FnOnce(&mut dvg_train::Config)) -> dvg_train::Checkpoint {
    use dvgc::gen::{spec_text, Family};
    let text = spec_text(Family::Breadth, 2).unwrap();
    let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("breadth 2", text)).unwrap();
    let mut cfg = dvg_train::Config {
        steps: 12_000,
        envs: 64,
        epochs: 2,
        minibatches: 2,
        hidden: vec![16, 16],
        threads: 1,
        eval_every: 0,
        ..Default::default()
    };
    vary(&mut cfg);
    dvg_train::train(&spec, &dvg, &cfg, &mut ())
        .unwrap()
        .checkpoint
}

/// PPO has no DVG nodes, so the VDPPO-only `safety_bound` cannot change
/// it: the same seed gives bit-identical networks with it on and off
/// (bench/breadth_depth keeps PPO runs current across it on that ground),
/// while VDPPO's networks do change with it.
#[test]
fn ppo_ignores_vdppo_only_settings() {
    use dvg_train::Algo;
    let run = |algo: Algo, safety_bound: bool| {
        tiny_breadth2_run(|c| {
            c.algo = algo;
            c.safety_bound = safety_bound;
        })
    };
    let (ppo_off, ppo_on) = (run(Algo::Ppo, false), run(Algo::Ppo, true));
    assert_eq!(ppo_off.actor.params, ppo_on.actor.params);
    assert_eq!(ppo_off.critic.params, ppo_on.critic.params);
    let (vdppo_off, vdppo_on) = (run(Algo::Vdppo, false), run(Algo::Vdppo, true));
    assert_ne!(vdppo_off.critic.params, vdppo_on.critic.params);
}

/// `safety_bound_floor` bounds the bound from below: at 1 (no avoid
/// value exceeds it: predicates are clipped to ±1) the bound never binds
/// and training is bit-identical to no bound; at 0.1 it binds less often
/// than the plain bound, so the networks differ from the plain bound's.
#[test]
fn safety_bound_floor_limits_the_bound() {
    let run = |safety_bound: bool, floor: Option<f32>| {
        tiny_breadth2_run(|c| {
            c.safety_bound = safety_bound;
            c.safety_bound_floor = floor;
        })
        .critic
        .params
    };
    let off = run(false, None);
    let bound = run(true, None);
    assert_eq!(run(true, Some(1.0)), off);
    assert_ne!(bound, off);
    assert_ne!(run(true, Some(0.1)), bound);
}

/// `difficulty_shares` moves environments only when it is above 0: at 0
/// training is bit-identical to the setting unset; at 0.5 the breadth 2
/// DVG's nodes' critic errors differ, environments move, and so do the
/// networks.
#[test]
fn difficulty_shares_move_environments_only_when_set() {
    let run = |share: Option<f32>| {
        tiny_breadth2_run(|c| c.difficulty_shares = share)
            .critic
            .params
    };
    let unset = run(None);
    assert_eq!(run(Some(0.0)), unset);
    assert_ne!(run(Some(0.5)), unset);
}

/// `safety_advantage` changes what the actor climbs (breadth 2: every
/// reach node has the `G` safety node as its Avoid node), so the actor
/// differs from the run without it.
#[test]
fn safety_advantage_changes_the_actor() {
    let run = |w: Option<f32>| tiny_breadth2_run(|c| c.safety_advantage = w).actor.params;
    assert_ne!(run(Some(0.5)), run(None));
}

/// With `difficulty_shares` every curve point records environments per
/// node that add up to the batch (64) over every node of the breadth 2
/// DVG, and `plot::shares` draws them; without it the points record none
/// and no picture is drawn.
#[test]
fn difficulty_shares_are_recorded_and_drawn() {
    use dvgc::gen::{spec_text, Family};
    let text = spec_text(Family::Breadth, 2).unwrap();
    let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("breadth 2", text)).unwrap();
    let curve = |share: Option<f32>| {
        let cfg = dvg_train::Config {
            steps: 12_000,
            envs: 64,
            epochs: 1,
            minibatches: 2,
            hidden: vec![16],
            threads: 1,
            eval_every: 0,
            difficulty_shares: share,
            ..Default::default()
        };
        dvg_train::train(&spec, &dvg, &cfg, &mut ()).unwrap().curve
    };
    let with = curve(Some(0.5));
    assert!(!with.is_empty());
    for p in &with {
        assert_eq!(p.envs_per_node.len(), dvg.nodes.len());
        assert_eq!(p.envs_per_node.iter().sum::<usize>(), 64);
    }
    let out = std::env::temp_dir().join(format!("dvg-shares-{}.png", std::process::id()));
    assert!(dvg_train::plot::shares(&out, "breadth 2", &with).unwrap());
    assert!(std::fs::metadata(&out).unwrap().len() > 1000);
    std::fs::remove_file(&out).ok();
    let without = curve(None);
    assert!(without.iter().all(|p| p.envs_per_node.is_empty()));
    assert!(!dvg_train::plot::shares(&out, "breadth 2", &without).unwrap());
    assert!(std::fs::metadata(&out).is_err());
}

/// The ablation figure's typed record reads every run the benchmark has
/// recorded, and the figure draws from them.
#[test]
fn ablation_figure_reads_the_recorded_runs() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../bench/results/breadth_depth.json"
    );
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let records = doc["runs"].as_array().unwrap();
    assert!(!records.is_empty());
    let runs: Vec<dvg_train::plot::AblationRun> = records
        .iter()
        .map(|r| serde_json::from_value(r.clone()).unwrap())
        .collect();
    for (run, record) in runs.iter().zip(records) {
        assert_eq!(run.n as u64, record["n"].as_u64().unwrap());
        assert_eq!(run.success_rate, record["success_rate"].as_f64().unwrap());
    }
    let out = std::env::temp_dir().join(format!("dvg-ablation-{}.png", std::process::id()));
    dvg_train::plot::ablation(&out, &runs).unwrap();
    assert!(std::fs::metadata(&out).unwrap().len() > 1000);
    std::fs::remove_file(&out).ok();
}

/// `dvgc gen agents 3`: the dense `obstacles` and `collide` propositions
/// have the signs of the simulator's sparse signals (any agent in a box;
/// any pair closer than 0.4), and take the dense value of the closest
/// call, computed here from the positions.
#[test]
fn generated_agent_propositions_have_the_sparse_signs() {
    use dvg_sim::double_int::{obstacle_clearance, Batch, COLLIDE};
    use dvgc::gen::{Family, COLLIDE_SCALE};
    let g = Generated::new(Family::Agents, 3);
    let (task, env) = (&g.task, &g.env);
    assert_eq!(task.agents, 3);
    let offset = |name: &str| g.offset(name);
    let ap = |name: &str| g.ap(name);
    let mut rng = dvgc::quant::SplitMix64(5);
    let mut sig = vec![0.0f32; env.signal_dim()];
    let (mut collisions, mut in_boxes) = (0, 0);
    for _ in 0..20_000 {
        // Agents 1 and 2 near agent 0, so pairs straddle the collision distance.
        let (x0, y0) = (rng.symmetric() * 4.5, rng.symmetric() * 4.5);
        let px = vec![x0, x0 + rng.symmetric() * 0.8, x0 + rng.symmetric() * 1.5];
        let py = vec![y0, y0 + rng.symmetric() * 0.8, y0 + rng.symmetric() * 1.5];
        let b = Batch {
            envs: 1,
            px: px.clone(),
            py: py.clone(),
            vx: vec![0.0; 3],
            vy: vec![0.0; 3],
        };
        env.signals(&b, 0, &mut sig);
        let collide = dvg_runtime::vm::run(&task.aps[ap("collide")], &sig);
        assert_eq!(collide > 0.0, sig[offset("collide")] > 0.0, "{px:?} {py:?}");
        let closest = [(0, 1), (0, 2), (1, 2)]
            .iter()
            .map(|&(i, k)| (px[i] - px[k]).hypot(py[i] - py[k]))
            .fold(f32::INFINITY, f32::min);
        if closest < COLLIDE {
            collisions += 1;
            assert_eq!(collide, 1.0);
        } else {
            let want = -0.1 - 0.9 * ((closest - COLLIDE) / COLLIDE_SCALE).clamp(0.0, 1.0);
            assert!((collide - want).abs() < 1e-5, "{collide} vs {want}");
        }
        let obstacles = dvg_runtime::vm::run(&task.aps[ap("obstacles")], &sig);
        assert_eq!(obstacles > 0.0, sig[offset("obstacles")] > 0.0);
        let worst = (0..3)
            .map(|i| obstacle_clearance(px[i], py[i]))
            .fold(f32::INFINITY, f32::min);
        in_boxes += usize::from(worst < 0.0);
        assert_eq!(
            obstacles == 1.0,
            worst < 0.0,
            "clearance {worst}: {obstacles}"
        );
    }
    assert!(
        collisions > 500 && in_boxes > 500,
        "{collisions} {in_boxes}"
    );
}

/// Two agents through the whole pipeline: a short VDPPO run on `dvgc gen
/// agents 2`, its checkpoint exported to an int8 blob that names 2 agents
/// × 9 lattice actions, and that blob driving the simulator through
/// `dvg_runtime::Runtime` as `dvgc eval --int8` does, in step with the
/// float networks on the same initial states.
#[test]
fn two_agents_train_compile_and_fly_through_the_runtime() {
    let text = dvgc::gen::spec_text(dvgc::gen::Family::Agents, 2).unwrap();
    through_the_runtime("agents 2", text, 2, false);
}

/// Three agents with one actor shared between them (`shared_actor`):
/// the checkpoint's actor is one agent's network (9 logits), the blob
/// carries the agents' views, and the runtime, reading the views from the
/// blob by its own code, flies as the float networks do.
#[test]
fn a_shared_actor_trains_compiles_and_flies_through_the_runtime() {
    let text = dvgc::gen::spec_text(dvgc::gen::Family::Agents, 3).unwrap();
    through_the_runtime("agents 3, shared actor", text, 3, true);
}

/// Delivery (two drones and the truck) through the same pipeline.
#[test]
fn delivery_trains_compiles_and_flies_through_the_runtime() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../specs/delivery.tl");
    through_the_runtime(
        "delivery.tl",
        std::fs::read_to_string(path).unwrap(),
        3,
        false,
    );
}

/// Herding (two herders, three sheep moved by their own policy) through
/// the same pipeline.
#[test]
fn herding_trains_compiles_and_flies_through_the_runtime() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../specs/herding.tl");
    through_the_runtime(
        "herding.tl",
        std::fs::read_to_string(path).unwrap(),
        2,
        false,
    );
}

/// The hardware layouts build trainable tasks whose propositions read the
/// simulators' own predicates: at 256 evaluation starts each proposition's
/// program gives the sign of its signal, and no start is already unsafe.
#[test]
fn hardware_variants_build_their_tasks() {
    for (file, unsafe_ap) in [("delivery_hardware.tl", "nf"), ("herding_hardware.tl", "c")] {
        let path = format!("{}/../specs/{file}", env!("CARGO_MANIFEST_DIR"));
        let text = std::fs::read_to_string(path).unwrap();
        let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new(file, text)).unwrap();
        let task = dvg_train::task::Task::new(&spec, &dvg).unwrap();
        assert_eq!(task.dim, task.env.signal_dim());
        let ap = spec.aps.iter().position(|a| a.name == unsafe_ap).unwrap();
        let states = task.env.initial(256, 11);
        let mut sig = vec![0.0f32; task.dim];
        for e in 0..256 {
            task.env.signals(&states, e, &mut sig);
            assert!(
                dvg_runtime::vm::run(&task.aps[ap], &sig) < 0.0,
                "{file}: start {e}"
            );
            assert!(!task.env.terminated(&states, e));
        }
    }
}

/// A 150 k-step VDPPO run on `text`, exported, compiled and run through the
/// runtime: the blob names `agents` × 9 actions, the runtime answers every
/// agent, and on 64 initial states the int8 blob moves the agents as the
/// float networks do after the first step (the positions depend on every
/// agent's action), but where the quantised actor flips a near-tie of this
/// barely trained one: at least 48 of 64. A wiring error (agents or axes
/// swapped, a wrong input scale) moves almost every first step elsewhere:
/// a wrong action matches by chance 1 time in 9 per agent. (Delivery with
/// its dense inputs: 51 of 64 here; trained policies agree far more, see
/// bench/tasks' node agreement.)
fn through_the_runtime(name: &str, text: String, agents: u8, shared_actor: bool) {
    use dvg_train::eval::{evaluate, evaluate_int8, EVAL_SEED};
    use dvg_train::{train, Config};
    let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new(name, text)).unwrap();
    let cfg = Config {
        steps: 150_000,
        envs: 256,
        rollout: 30,
        hidden: vec![32, 32],
        threads: 2,
        eval_every: 0,
        shared_actor,
        ..Config::default()
    };
    let trained = train(&spec, &dvg, &cfg, &mut ()).unwrap();
    let ck = &trained.checkpoint;
    let per_run = if shared_actor { 1 } else { usize::from(agents) };
    assert_eq!(ck.actor.outputs(), 9 * per_run);
    assert_eq!(ck.actor_views.is_some(), shared_actor);
    let policy = dvg_train::export(&spec, &dvg, ck).unwrap();
    let blob = dvgc::blob::networks::network_blob(&spec, &dvg, &policy).unwrap();
    let mut rt = dvg_runtime::Runtime::new(&blob).unwrap();
    let p = rt.blob().payload;
    assert_eq!((p.agents, p.actions.count()), (agents, 9));
    let task = dvg_train::task::Task::new(&spec, &dvg).unwrap();
    let states = task.env.initial(64, 3);
    let mut sig = vec![0.0f32; task.dim];
    for e in 0..64 {
        task.env.signals(&states, e, &mut sig);
        rt.reset();
        let step = rt.step(&sig).unwrap();
        assert_eq!(step.agent_actions().len(), usize::from(agents));
        assert!(step.agent_actions().iter().all(|&a| a < 9));
    }
    let float = evaluate(&spec, &dvg, ck, 64, EVAL_SEED, 2).unwrap();
    let int8 = evaluate_int8(&spec, &dvg, ck, 64, EVAL_SEED, 2).unwrap();
    let first_same = float
        .paths
        .iter()
        .zip(&int8.paths)
        .filter(|(a, b)| a.positions.len() > 1 && a.positions.get(1) == b.positions.get(1))
        .count();
    let nodes_same: usize = float
        .paths
        .iter()
        .zip(&int8.paths)
        .map(|(a, b)| {
            a.nodes
                .iter()
                .zip(&b.nodes)
                .take_while(|(x, y)| x == y)
                .count()
        })
        .sum();
    let steps: usize = float.paths.iter().map(|a| a.nodes.len()).sum();
    println!(
        "{name} after {} steps ({:.0} steps/s): float {:.1} %, int8 {:.1} %; first step alike on {first_same}/64, node sequences alike for {nodes_same}/{steps} steps",
        ck.env_steps,
        trained.env_steps_per_s,
        100.0 * float.success_rate,
        100.0 * int8.success_rate
    );
    assert_eq!(float.paths.len(), 64);
    // Beside the blob, on the same signals, the float executive switches
    // nodes as the int8 one does (a float evaluation compares nothing).
    assert_eq!(float.node_agreement, None);
    let nodes = int8.node_agreement.unwrap();
    assert!(nodes >= 0.9, "same node on {:.1} % of steps", 100.0 * nodes);
    assert!(
        first_same >= 48,
        "first steps differ on {} of 64",
        64 - first_same
    );
}

/// A generated spec with its trainable task and simulator, and where its
/// signals and propositions are.
struct Generated {
    spec: dvgc::Spec,
    task: dvg_train::task::Task,
    env: dvg_sim::double_int::DoubleInt,
    layout: Vec<dvg_sim::double_int::Signal>,
}

impl Generated {
    fn new(family: dvgc::gen::Family, n: usize) -> Self {
        use dvg_sim::double_int::DoubleInt;
        let text = dvgc::gen::spec_text(family, n).unwrap();
        let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("generated", text)).unwrap();
        let task = dvg_train::task::Task::new(&spec, &dvg).unwrap();
        let agents = task.agents;
        Generated {
            spec,
            task,
            env: DoubleInt::new(agents, n),
            layout: DoubleInt::signal_layout(agents, n),
        }
    }

    /// The offset of a signal in the state vector.
    fn offset(&self, name: &str) -> usize {
        let mut at = 0;
        for signal in &self.layout {
            if signal.name == name {
                return at;
            }
            at += signal.width;
        }
        panic!("no signal {name}");
    }

    /// The index of a proposition in the task's programs.
    fn ap(&self, name: &str) -> usize {
        self.spec.aps.iter().position(|a| a.name == name).unwrap()
    }
}

/// A PPO-LSTM checkpoint (trunk and heads) round-trips through JSON,
/// evaluates with its memory carried through the episode, and is refused
/// by the blob export; one whose heads do not read the trunk's width is
/// refused.
#[test]
fn ppo_lstm_checkpoints_round_trip_evaluate_and_are_not_compiled() {
    use dvg_train::{Algo, Checkpoint};
    use dvgc::gen::{spec_text, Family};
    let ck = tiny_breadth2_run(|c| {
        c.algo = Algo::PpoLstm;
        c.train_horizon = Some(300);
    });
    let text = spec_text(Family::Breadth, 2).unwrap();
    let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("breadth 2", text)).unwrap();
    let lstm = ck.lstm.clone().expect("a trunk");
    assert_eq!((lstm.inputs, lstm.hidden), (ck.state_dim, 16));
    assert_eq!(ck.actor.sizes[0], 16);
    let back = Checkpoint::from_json(&ck.to_json().unwrap(), &spec, &dvg).unwrap();
    assert_eq!(back.lstm, ck.lstm);
    let r = dvg_train::eval::evaluate(&spec, &dvg, &back, 16, 1, 1).unwrap();
    assert_eq!(r.episodes, 16);
    assert!(dvg_train::export(&spec, &dvg, &back).is_err());
    let mut wrong = serde_json::to_value(&ck).unwrap();
    wrong["lstm"]["hidden"] = serde_json::json!(17);
    assert!(Checkpoint::from_json(&wrong.to_string(), &spec, &dvg).is_err());
    let mut no_trunk = serde_json::to_value(&ck).unwrap();
    no_trunk.as_object_mut().unwrap().remove("lstm");
    assert!(Checkpoint::from_json(&no_trunk.to_string(), &spec, &dvg).is_err());
}

/// An LCRL checkpoint reads the state and the automaton state's one-hot:
/// it round-trips through JSON against the spec (the automaton rebuilt
/// from the formula has the same states), evaluates, and is refused by
/// the blob export with the reason; a checkpoint whose one-hot does not
/// fit the automaton is refused.
#[test]
fn lcrl_checkpoints_round_trip_evaluate_and_are_not_compiled() {
    use dvg_train::{Algo, Checkpoint};
    use dvgc::gen::{spec_text, Family};
    let ck = tiny_breadth2_run(|c| {
        c.algo = Algo::Lcrl;
        c.train_horizon = Some(300);
    });
    let text = spec_text(Family::Breadth, 2).unwrap();
    let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("breadth 2", text)).unwrap();
    let states = dvg_train::lcrl::Product::of(&dvg).unwrap().states();
    assert_eq!(ck.algo, Algo::Lcrl);
    assert_eq!(ck.nodes, states);
    assert_eq!(ck.actor.sizes[0], ck.state_dim + states);
    let back = Checkpoint::from_json(&ck.to_json().unwrap(), &spec, &dvg).unwrap();
    assert_eq!(back.actor, ck.actor);
    let r = dvg_train::eval::evaluate(&spec, &dvg, &back, 16, 1, 1).unwrap();
    assert_eq!(r.episodes, 16);
    assert!((0.0..=1.0).contains(&r.success_rate));
    let Err(refused) = dvg_train::export(&spec, &dvg, &back) else {
        panic!("an LCRL checkpoint was exported to the blob");
    };
    let refused = refused.to_string();
    assert!(refused.contains("VDPPO"), "{refused}");
    let mut wrong = serde_json::to_value(&ck).unwrap();
    wrong["nodes"] = serde_json::json!(states + 1);
    assert!(Checkpoint::from_json(&wrong.to_string(), &spec, &dvg).is_err());
}

/// Settings that cannot train are refused with the reason: TL-MPPI is a
/// planner, a training episode needs a step, ε is a share; the baselines'
/// names parse.
#[test]
fn baseline_settings_are_checked() {
    use dvg_train::{Algo, Config};
    let err = |t: &str| Config::from_toml(t).unwrap_err().to_string();
    assert!(
        err("algo = \"mppi\"").contains("planner"),
        "{}",
        err("algo = \"mppi\"")
    );
    assert!(err("train_horizon = 0").contains("train_horizon"));
    assert!(err("automaton_epsilon = 1.5").contains("automaton_epsilon"));
    assert!(err("entry_starts = 1.5").contains("entry_starts"));
    assert!(err("algo = \"ppo\"\nentry_starts = 0.5").contains("only VDPPO"));
    assert!(err("difficulty_shares = -0.1").contains("difficulty_shares"));
    assert!(err("safety_advantage = -1").contains("safety_advantage"));
    assert!(err("algo = \"ppo\"\nsafety_advantage = 0.5").contains("only VDPPO"));
    assert!(err("algo = \"lcrl\"\ndifficulty_shares = 0.5").contains("only VDPPO"));
    assert_eq!(
        Config::from_toml("entry_starts = 0.2")
            .unwrap()
            .entry_starts,
        Some(0.2)
    );
    assert_eq!(
        Config::from_toml("algo = \"ppo-lstm\"").unwrap().algo,
        Algo::PpoLstm
    );
    assert_eq!(
        Config::from_toml("algo = \"lcrl\"").unwrap().algo,
        Algo::Lcrl
    );
    for a in [
        Algo::Vdppo,
        Algo::Ppo,
        Algo::PpoLstm,
        Algo::Lcrl,
        Algo::Mppi,
    ] {
        assert_eq!(
            serde_json::to_value(a).unwrap(),
            a.name(),
            "records name {a:?} as settings do"
        );
    }
}
