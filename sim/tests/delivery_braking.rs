//! Delivery's evaluation starts are safe to hold: a policy that only
//! brakes (each agent commands against its own velocity while it is
//! faster than 0.2 m/s, then lets the zero command bleed the rest off)
//! keeps almost every start clear of the boxes, the edge and the other
//! drone for the evaluation's 200 steps. Why: the learned Avoid node of
//! Delivery's safety alone keeps 69–91 % of them safe after 5 M steps
//! (docs/train.md, "Stay prior"), and this is what the start
//! distribution allows. The bound comes from the
//! dynamics, not from the code: a drone braking at its 2 m/s² from
//! 1 m/s stops within 0.24 m (steps of 0.2 s: 0.16 + 0.08 m), every start
//! is at least 0.45 m from a box, so only two kinds of start can fail:
//! within 0.24 m of the edge band (`oob` beyond |x| or |y| = 4.8, starts
//! drawn within 4.7) while moving outwards — about 3 % of the arena's
//! width per side, half of them moving out, for two coordinates of two
//! drones, about 6 % — and the drones drawn close enough, and flying at
//! each other fast enough, to meet before they stop (the starts keep them
//! 0.4 apart; within 0.88 of each other: about π·0.88²/88 ≈ 3 %, of which
//! a fraction converge). So at least 93 % must survive. (Measured: 247
//! of 256.)

use dvg_runtime::actions::ActionSet;
use dvg_sim::delivery::{Delivery, Variant, AGENTS};

/// The lattice action commanding `(ax, ay)`.
fn lattice(ax: i8, ay: i8) -> u8 {
    (0..9u8)
        .find(|&a| ActionSet::Lattice.direction(a) == Some([ax, ay]))
        .expect("the lattice has every direction")
}

fn against(v: f32) -> i8 {
    if v > 0.2 {
        -1
    } else if v < -0.2 {
        1
    } else {
        0
    }
}

#[test]
fn braking_keeps_almost_every_evaluation_start_safe() {
    let sim = Delivery::new(Variant::Sim);
    let envs = 256;
    let mut b = sim.initial(envs, 0xE7A1_5EED);
    let mut safe = vec![true; envs];
    for _ in 0..200 {
        let actions: Vec<u8> = (0..envs * AGENTS)
            .map(|k| lattice(against(b.vx[k]), against(b.vy[k])))
            .collect();
        sim.step(&mut b, &actions, 1);
        for (e, s) in safe.iter_mut().enumerate() {
            let k = e * AGENTS;
            let gap = (b.px[k] - b.px[k + 1]).hypot(b.py[k] - b.py[k + 1]);
            if sim.terminated(&b, e) || gap < 0.4 {
                *s = false;
            }
        }
    }
    let kept = safe.iter().filter(|&&s| s).count();
    eprintln!("braking keeps {kept} of {envs} starts safe");
    assert!(kept * 100 >= envs * 93, "{kept} of {envs}");
}
