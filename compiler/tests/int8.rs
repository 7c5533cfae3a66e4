//! Quantised networks (int8 weights, int16 activations) against their
//! float reference: on random networks up to 64→256→256→18 and 10 000
//! random inputs each, every output is within the bound derived from the
//! quantisation steps, and each agent's chosen action (argmax of its 9
//! logits) agrees on ≥ 99 % of inputs (the runtime/blob issue's goal; the
//! disagreements are printed with `--nocapture`, all near-ties).
//!
//! The tanh tests also print what int8 *activations* would allow at best:
//! the float network with weights, hidden activations and inputs rounded
//! to int8 steps (nearest, no other error) agrees on about 99.0 % only —
//! why the runtime's activations are int16 (`dvg_runtime::mlp`).

use dvg_runtime::mlp::{requantize, rounding_divide_by_pot, Activation};
use dvgc::quant::{quantize, quantize_multiplier, FloatMlp, SplitMix64};

fn argmax(v: &[f32]) -> usize {
    v.iter()
        .enumerate()
        .fold(0, |b, (i, &x)| if x > v[b] { i } else { b })
}

fn check(sizes: &[usize], hidden: Activation, seed: u64) {
    let net = FloatMlp::random(sizes, hidden, 1.5, seed);
    let mut rng = SplitMix64(seed ^ 0xABCD);
    let sample =
        |rng: &mut SplitMix64| (0..sizes[0]).map(|_| rng.symmetric()).collect::<Vec<f32>>();
    let calibration: Vec<Vec<f32>> = (0..512).map(|_| sample(&mut rng)).collect();
    let q = quantize(&net, &calibration);
    let n = 10_000;
    let mut disagree = Vec::new();
    let (mut decisions, mut whole_agree) = (0usize, 0usize);
    let mut worst_ratio = 0.0f32;
    for t in 0..n {
        let x = sample(&mut rng);
        let yf = net.forward(&x);
        let yq = q.forward(&x);
        let bound = q.error_bound(&net, &x);
        assert_eq!(yq.len(), yf.len());
        for o in 0..yf.len() {
            let err = (yq[o] - yf[o]).abs();
            assert!(
                err <= bound[o],
                "{sizes:?} input {t} output {o}: |{} - {}| = {err} > bound {}",
                yq[o],
                yf[o],
                bound[o]
            );
            worst_ratio = worst_ratio.max(err / bound[o]);
        }
        let per_agent = if yf.len() % 9 == 0 { 9 } else { yf.len() };
        for (a, (f, i)) in yf.chunks(per_agent).zip(yq.chunks(per_agent)).enumerate() {
            decisions += 1;
            if argmax(i) != argmax(f) {
                let mut sorted = f.to_vec();
                sorted.sort_by(|a, b| b.total_cmp(a));
                disagree.push((t, a, argmax(f), argmax(i), sorted[0] - sorted[1]));
            }
        }
        if argmax(&yq) == argmax(&yf) {
            whole_agree += 1;
        }
    }
    let rate = 1.0 - disagree.len() as f64 / decisions as f64;
    println!(
        "{sizes:?} {hidden:?}: per-agent argmax agreement {:.2} % ({decisions} decisions), whole-vector argmax {:.2} %, worst error / bound {worst_ratio:.3}, {} params in {} table bytes",
        rate * 100.0,
        100.0 * whole_agree as f64 / n as f64,
        net.parameters(),
        q.table_bytes()
    );
    for (t, a, f, i, gap) in &disagree {
        println!(
            "  input {t} agent {a}: float argmax {f}, quantised argmax {i}, float top-2 gap {gap:.5}"
        );
    }
    assert!(
        rate >= 0.99,
        "{sizes:?} {hidden:?}: argmax agreement {:.2} % < 99 %",
        rate * 100.0
    );
    if hidden == Activation::Tanh {
        ideal_rounding_agreement(&net, sizes[0], seed);
    }
}

/// Argmax agreement of the float network with each quantity rounded to
/// its int8 step and nothing else: per-channel weights (max |w| / 127),
/// tanh outputs (1/127), inputs in [-1, 1] (2/255); each alone, then all.
fn ideal_rounding_agreement(net: &FloatMlp, inputs: usize, seed: u64) {
    let forward = |x: &[f32], weights: bool, acts: bool, input: bool| {
        let mut cur: Vec<f32> = if input {
            x.iter()
                .map(|v| ((v + 1.0) * 127.5).round() / 127.5 - 1.0)
                .collect()
        } else {
            x.to_vec()
        };
        for (k, l) in net.layers.iter().enumerate() {
            let last = k + 1 == net.layers.len();
            cur = (0..l.outputs)
                .map(|o| {
                    let row = &l.weights[o * l.inputs..][..l.inputs];
                    let step = row.iter().fold(0.0f32, |a, w| a.max(w.abs())) / 127.0;
                    let pre = row
                        .iter()
                        .zip(&cur)
                        .map(|(w, x)| if weights { (w / step).round() * step } else { *w } * x)
                        .sum::<f32>()
                        + l.bias[o];
                    match (last, acts) {
                        (true, _) => pre,
                        (false, true) => (pre.tanh() * 127.0).round() / 127.0,
                        (false, false) => pre.tanh(),
                    }
                })
                .collect();
        }
        cur
    };
    let mut rng = SplitMix64(seed ^ 0x1DEA);
    let xs: Vec<Vec<f32>> = (0..10_000)
        .map(|_| (0..inputs).map(|_| rng.symmetric()).collect())
        .collect();
    let mut line = String::from("  ideal int8 rounding, argmax agreement:");
    for (what, w, a, i) in [
        ("weights", true, false, false),
        ("activations", false, true, false),
        ("inputs", false, false, true),
        ("all", true, true, true),
    ] {
        let (mut agree, mut n) = (0usize, 0usize);
        for x in &xs {
            let (f, q) = (net.forward(x), forward(x, w, a, i));
            for (a, b) in f.chunks(9).zip(q.chunks(9)) {
                n += 1;
                agree += usize::from(argmax(a) == argmax(b));
            }
        }
        line += &format!(" {what} {:.2} %", 100.0 * agree as f64 / n as f64);
    }
    println!("{line}");
}

#[test]
fn small_tanh_network() {
    check(&[8, 16, 4], Activation::Tanh, 1);
}

#[test]
fn herding_sized_tanh_network() {
    check(&[30, 128, 128, 18], Activation::Tanh, 2);
}

#[test]
fn largest_tanh_network() {
    check(&[64, 256, 256, 18], Activation::Tanh, 3);
}

#[test]
fn relu_network() {
    check(&[64, 256, 256, 18], Activation::Relu, 4);
}

#[test]
fn fixed_point_helpers_match_their_definitions() {
    // Rounding right shift: half away from zero.
    assert_eq!(rounding_divide_by_pot(5, 1), 3);
    assert_eq!(rounding_divide_by_pot(-5, 1), -3);
    assert_eq!(rounding_divide_by_pot(4, 1), 2);
    assert_eq!(rounding_divide_by_pot(-4, 2), -1);
    // requantize(acc, m, s) ≈ acc · real for the multiplier of `real`.
    let mut rng = SplitMix64(9);
    for _ in 0..10_000 {
        let real = 10f64.powf(rng.symmetric() as f64 * 6.0);
        let (m, s) = quantize_multiplier(real);
        assert!((1 << 30..=i32::MAX).contains(&m), "{real}: {m}");
        let acc = (rng.next_u64() % 2_000_001) as i32 - 1_000_000;
        let want = acc as f64 * real;
        if want.abs() > 1e9 {
            continue;
        }
        let got = requantize(acc, m, s) as f64;
        // Two roundings (high multiply, then the right shift): at most
        // 1/2 + 1/2^(right+1) from the exact product.
        let right = (-i32::from(s)).max(0);
        let tolerance = 0.5 + 0.5 / 2f64.powi(right) + want.abs() * 1e-8 + 1e-9;
        assert!(
            (got - want).abs() <= tolerance,
            "{acc} x {real}: {got} vs {want}"
        );
    }
}
