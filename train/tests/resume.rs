//! Resuming a training run from a [`Snapshot`]: the ground truth is the
//! same run uninterrupted, which a resumed run must reproduce to the bit
//! (its kept and final checkpoints, and its curve but for wall-clock
//! times), whichever snapshot it resumes from; and snapshots that do not
//! fit the run are refused with the reason.

use dvg_train::{train, train_from, Algo, Checkpoint, Config, CurvePoint, Progress, Snapshot};

/// Keeps every snapshot as the JSON a file would hold, and counts the
/// iterations trained.
#[derive(Default)]
struct Snapshots(Vec<String>, usize);

impl Progress for Snapshots {
    fn iteration(&mut self, _: &CurvePoint, _: &[f64]) {
        self.1 += 1;
    }
    fn snapshot(&mut self, s: &Snapshot) {
        self.0.push(s.to_json().expect("a snapshot serialises"));
    }
}

fn compiled(name: &str, text: &str) -> (dvgc::spec::Spec, dvgc::dvg::Dvg) {
    dvgc::spec_to_dvg(&dvgc::Source::new(name, text.to_string())).unwrap()
}

fn breadth(n: usize) -> (dvgc::spec::Spec, dvgc::dvg::Dvg) {
    let text = dvgc::gen::spec_text(dvgc::gen::Family::Breadth, n).unwrap();
    compiled(&format!("breadth {n}"), &text)
}

/// A short run validated every iteration (`envs · rollout` steps), two
/// threads, as the benchmarks train.
fn short(algo: Algo) -> Config {
    Config {
        algo,
        seed: 7,
        steps: 4 * 32 * 30,
        envs: 32,
        rollout: 30,
        epochs: 2,
        minibatches: 2,
        hidden: vec![16, 16],
        threads: 2,
        eval_every: 32 * 30,
        eval_episodes: 8,
        keep_best: true,
        ..Config::default()
    }
}

fn json(ck: &Checkpoint) -> String {
    ck.to_json().unwrap()
}

/// What a curve point says but its wall-clock time.
fn untimed(curve: &[CurvePoint]) -> Vec<String> {
    curve
        .iter()
        .map(|p| {
            format!(
                "{} {:?} {:?} {:?} {:?} {:?}",
                p.env_steps, p.value_loss, p.entropy, p.crash_rate, p.success_rate, p.envs_per_node
            )
        })
        .collect()
}

/// Trains `cfg` uninterrupted, then again from each of the run's
/// snapshots (read back from JSON), and asserts every resumed run ends
/// where the uninterrupted one did.
fn resumes_bit_for_bit(spec: &dvgc::spec::Spec, dvg: &dvgc::dvg::Dvg, cfg: &Config) {
    let mut snapshots = Snapshots::default();
    let whole = train(spec, dvg, cfg, &mut snapshots).unwrap();
    assert_eq!(
        snapshots.0.len(),
        4,
        "a snapshot after each of the four validations"
    );
    // The last snapshot is taken after the last iteration: resuming from
    // it trains nothing and must still give the same result.
    for (k, text) in snapshots.0.iter().enumerate() {
        let snapshot = Snapshot::from_json(text).unwrap();
        assert_eq!(snapshot.env_steps(), (k as u64 + 1) * 32 * 30);
        let mut part = Snapshots::default();
        let resumed = train_from(spec, dvg, cfg, Some(snapshot), &mut part).unwrap();
        let what = format!("{} resumed after validation {k}", cfg.algo.name());
        // It went on from the snapshot rather than starting again (which
        // would end the same).
        assert_eq!(part.1, 3 - k, "{what}: iterations trained");
        assert_eq!(
            json(&resumed.checkpoint),
            json(&whole.checkpoint),
            "{what}: kept checkpoint"
        );
        assert_eq!(
            json(&resumed.last_checkpoint),
            json(&whole.last_checkpoint),
            "{what}: final checkpoint"
        );
        assert_eq!(
            untimed(&resumed.curve),
            untimed(&whole.curve),
            "{what}: curve"
        );
    }
}

#[test]
fn vdppo_with_entry_starts_and_difficulty_shares_resumes_bit_for_bit() {
    let (spec, dvg) = breadth(2);
    let cfg = Config {
        entry_starts: Some(0.5),
        difficulty_shares: Some(0.5),
        dependency_shares: true,
        safety_bound: true,
        ..short(Algo::Vdppo)
    };
    resumes_bit_for_bit(&spec, &dvg, &cfg);
}

#[test]
fn the_baselines_resume_bit_for_bit() {
    let (spec, dvg) = breadth(2);
    for algo in [Algo::Ppo, Algo::Lcrl, Algo::PpoLstm] {
        let cfg = Config {
            anneal_lr: true,
            ..short(algo)
        };
        resumes_bit_for_bit(&spec, &dvg, &cfg);
    }
}

/// Delivery's batch carries each environment's target-jump stream, which
/// the snapshot must keep too.
#[test]
fn delivery_resumes_bit_for_bit() {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../specs/delivery.tl"))
            .unwrap();
    let (spec, dvg) = compiled("delivery.tl", &text);
    resumes_bit_for_bit(&spec, &dvg, &short(Algo::Vdppo));
}

/// A team with a shared actor (the snapshot keeps the agents' views).
#[test]
fn a_shared_actor_resumes_bit_for_bit() {
    let text = dvgc::gen::spec_text(dvgc::gen::Family::Agents, 2).unwrap();
    let (spec, dvg) = compiled("agents 2", &text);
    let cfg = Config {
        shared_actor: true,
        ..short(Algo::Vdppo)
    };
    resumes_bit_for_bit(&spec, &dvg, &cfg);
}

/// A budget larger than the snapshot's goes on training (without
/// annealing); a smaller one, other settings, another spec, another
/// format or a file that is not a snapshot are refused, each saying why.
#[test]
fn snapshots_that_do_not_fit_the_run_are_refused() {
    let (spec, dvg) = breadth(2);
    let cfg = short(Algo::Vdppo);
    let mut snapshots = Snapshots::default();
    train(&spec, &dvg, &cfg, &mut snapshots).unwrap();
    let second = || Snapshot::from_json(&snapshots.0[1]).unwrap();
    let refusal = |spec: &dvgc::spec::Spec, dvg: &dvgc::dvg::Dvg, cfg: &Config| match train_from(
        spec,
        dvg,
        cfg,
        Some(second()),
        &mut (),
    ) {
        Ok(_) => panic!("resumed a snapshot that does not fit"),
        Err(e) => e.to_string(),
    };

    let longer = Config {
        steps: cfg.steps + 32 * 30,
        ..cfg.clone()
    };
    let went_on = train_from(&spec, &dvg, &longer, Some(second()), &mut ()).unwrap();
    assert_eq!(went_on.last_checkpoint.env_steps, 5 * 32 * 30);

    let shorter = Config {
        steps: 32 * 30,
        ..cfg.clone()
    };
    let e = refusal(&spec, &dvg, &shorter);
    assert!(e.contains("more than the budget"), "{e}");

    let other = Config {
        entropy: 0.02,
        ..cfg.clone()
    };
    let e = refusal(&spec, &dvg, &other);
    assert!(e.contains("differing: entropy"), "{e}");
    // A setting the snapshot left out of its written settings (off).
    let switched_on = Config {
        agent_ratios: true,
        ..cfg.clone()
    };
    let e = refusal(&spec, &dvg, &switched_on);
    assert!(e.contains("differing: agent_ratios"), "{e}");

    let annealed = |steps| Config {
        anneal_lr: true,
        steps,
        ..cfg.clone()
    };
    let mut annealed_snapshots = Snapshots::default();
    train(&spec, &dvg, &annealed(cfg.steps), &mut annealed_snapshots).unwrap();
    let e = match train_from(
        &spec,
        &dvg,
        &annealed(cfg.steps * 2),
        Some(Snapshot::from_json(&annealed_snapshots.0[1]).unwrap()),
        &mut (),
    ) {
        Ok(_) => panic!("an annealed run's budget changed on resuming"),
        Err(e) => e.to_string(),
    };
    assert!(e.contains("anneal_lr"), "{e}");

    let (spec3, dvg3) = breadth(3);
    let e = refusal(&spec3, &dvg3, &cfg);
    assert!(e.contains("different spec"), "{e}");

    let renamed = snapshots.0[1].replacen("dvg-snapshot-1", "dvg-snapshot-0", 1);
    let e = Snapshot::from_json(&renamed).err().unwrap().to_string();
    assert!(e.contains("format `dvg-snapshot-0`"), "{e}");
    let e = Snapshot::from_json("{\"format\": 3}")
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("not a training snapshot"), "{e}");
    let truncated = &snapshots.0[1][..snapshots.0[1].len() / 2];
    assert!(Snapshot::from_json(truncated).is_err());
}
