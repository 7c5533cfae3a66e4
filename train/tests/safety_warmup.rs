//! `safety_warmup`: while it lasts, an ended episode is scored as though
//! the spec's safety obligations held at its last state.

/// `F t & G s` with `t`, `s` the agent's x and y: the guard `G s` and the
/// root `F t & G s` (reach `t & V[guard]`). At a last state with t = −0.3,
/// s = −0.8 (a crash: the obligation fails there), by hand: as written
/// the guard is worth s = −0.8 and the root min(t, −0.8) = −0.8; with the
/// obligations held the guard is worth +1 and the root t = −0.3.
#[test]
fn terminal_values_with_the_obligations_held_by_hand() {
    let text = "env double_int { agents = 1, targets = 1 }\nap t = agent0.pos[0]\nap s = agent0.pos[1]\nspec F t & G s\n";
    let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("warmup.tl", text)).unwrap();
    let task = dvg_train::task::Task::new(&spec, &dvg).unwrap();
    let guard = dvg.guard.unwrap().index();
    let root = dvg.root.index();
    assert_ne!(guard, root);
    let mut sig = vec![0.0f32; task.dim];
    sig[0] = -0.3;
    sig[1] = -0.8;
    let prop = |p: usize| dvg_runtime::vm::run(&task.props[p], &sig);
    let written = task.terminal_values(&prop, false);
    assert!((written[guard] + 0.8).abs() < 1e-6, "{written:?}");
    assert!((written[root] + 0.8).abs() < 1e-6, "{written:?}");
    let held = task.terminal_values(&prop, true);
    assert_eq!(held[guard], 1.0);
    assert!((held[root] + 0.3).abs() < 1e-6, "{held:?}");
}

/// A loop, as Delivery's: `G F t & G F u & G s` (t, u, s the agent's x,
/// y and x-velocity). Each loop member's target is `t ∧ s` (`u ∧ s`), its
/// avoid part `s`. At a last state t = 0.4, u = −0.2, s = −0.8, by hand:
/// as written every member is worth min(·, s) = −0.8; with the
/// obligations held the members are worth t = 0.4 and u = −0.2 (their
/// own targets, the safety conjunct lifted from the reach as well) and
/// the guard +1.
#[test]
fn a_loop_members_target_sheds_its_safety_conjuncts_while_held() {
    let text = "env double_int { agents = 1, targets = 1 }\nap t = agent0.pos[0]\nap u = agent0.pos[1]\nap s = agent0.vel[0]\nspec G F t & G F u & G s\n";
    let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("loop.tl", text)).unwrap();
    let task = dvg_train::task::Task::new(&spec, &dvg).unwrap();
    let members: Vec<usize> = (0..dvg.nodes.len())
        .filter(|&n| dvg.nodes[n].kind == dvgc::dvg::NodeKind::ReachAvoidLoop)
        .collect();
    assert_eq!(members.len(), 2, "{}", dvg.to_text());
    let guard = dvg.guard.unwrap().index();
    let mut sig = vec![0.0f32; task.dim];
    sig[0] = 0.4; // agent0.pos[0]
    sig[1] = -0.2; // agent0.pos[1]
    sig[2] = -0.8; // agent0.vel[0]
    let prop = |p: usize| dvg_runtime::vm::run(&task.props[p], &sig);
    let written = task.terminal_values(&prop, false);
    for &m in &members {
        assert!((written[m] + 0.8).abs() < 1e-6, "{written:?}");
    }
    let held = task.terminal_values(&prop, true);
    assert_eq!(held[guard], 1.0);
    let mut got: Vec<f32> = members.iter().map(|&m| held[m]).collect();
    got.sort_by(f32::total_cmp);
    assert!(
        (got[0] + 0.2).abs() < 1e-6 && (got[1] - 0.4).abs() < 1e-6,
        "{held:?}"
    );
}

/// Only VDPPO scores DVG nodes: the baselines refuse the setting.
#[test]
fn the_baselines_refuse_a_safety_warmup() {
    let cfg = dvg_train::Config {
        algo: dvg_train::Algo::Ppo,
        safety_warmup: Some(1000),
        ..dvg_train::Config::default()
    };
    let err = cfg.check().unwrap_err();
    assert!(err.to_string().contains("safety_warmup"), "{err}");
    let cfg = dvg_train::Config {
        safety_warmup: Some(1000),
        ..dvg_train::Config::default()
    };
    assert!(cfg.check().is_ok());
}
