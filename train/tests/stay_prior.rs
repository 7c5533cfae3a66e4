//! `stay_prior`: a fresh actor's logit of each agent's stay action (the
//! lattice's action 4, no motion) starts that much above the others.

use dvg_train::{ppo::Learner, task::Task, Algo, Config};

/// Agents 2 (a joint actor of 2 × 9 logits) and, with the shared actor,
/// one agent's 9: at any input the stay logit leads every other logit of
/// its agent by the prior, within what the near-zero initial weights
/// (last layer scaled by 0.01) add; without the prior no logit leads by
/// more than that.
#[test]
fn the_stay_action_starts_ahead_by_the_prior() {
    let text = dvgc::gen::spec_text(dvgc::gen::Family::Agents, 2).unwrap();
    let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("agents2.tl", text)).unwrap();
    let task = Task::new(&spec, &dvg).unwrap();
    for shared in [false, true] {
        for prior in [None, Some(2.0f32)] {
            let cfg = Config {
                envs: 4,
                threads: 1,
                shared_actor: shared,
                stay_prior: prior,
                ..Config::default()
            };
            let learner = Learner::new(&task, &cfg, None);
            let actor = &learner.actor;
            let x: Vec<f32> = (0..actor.inputs())
                .map(|k| ((k * 7 % 11) as f32 - 5.0) / 5.0)
                .collect();
            let z = actor.forward(&x, 1).output().to_vec();
            assert_eq!(z.len(), if shared { 9 } else { 18 });
            for agent in z.chunks_exact(9) {
                for (a, &l) in agent.iter().enumerate().filter(|&(a, _)| a != 4) {
                    let lead = agent[4] - l;
                    let want = prior.unwrap_or(0.0);
                    assert!(
                        (lead - want).abs() < 0.2,
                        "shared {shared}, prior {prior:?}: stay leads action {a} by {lead}"
                    );
                }
            }
        }
    }
}

/// The prior is a finite logit ≥ 0 and needs a feedforward actor.
#[test]
fn a_bad_prior_or_a_recurrent_actor_is_refused() {
    let with = |algo, p| Config {
        algo,
        stay_prior: Some(p),
        ..Config::default()
    };
    let refusal = |c: Config| c.check().unwrap_err().to_string();
    assert!(refusal(with(Algo::Vdppo, -1.0)).contains("stay_prior"));
    assert!(refusal(with(Algo::Vdppo, f32::NAN)).contains("stay_prior"));
    assert!(refusal(with(Algo::PpoLstm, 1.0)).contains("stay_prior"));
    for algo in [Algo::Vdppo, Algo::Ppo, Algo::Lcrl] {
        assert!(with(algo, 1.5).check().is_ok());
    }
}
