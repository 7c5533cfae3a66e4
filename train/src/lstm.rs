//! The recurrent trunk of the PPO-LSTM baseline: one LSTM layer over a
//! batch of sequences, forward and backward through time, with episode
//! starts inside a sequence (the state entering such a step is zero, and
//! no gradient flows back across it).
//!
//! Hand-written for the reason [`crate::mlp`] is: the GEMMs go through
//! `matrixmultiply` (the same `sgemm` helper, [`crate::dense`]) and the gates through the
//! rational [`tanh`] (σ(x) = (1 + tanh(x/2)) / 2), so the layer shares
//! the MLP's numerics; no tensor crate is needed for one layer.
//!
//! Only the recurrence is stepped: the input part of every step's gates
//! is one product before the steps, and the gradients of `W`, `U` and the
//! inputs one product each after them, since sgemm packs its operands on
//! every call (a profile of PPO-LSTM training put as much time in packing
//! as in multiplying); PPO-LSTM training 1.19× faster than stepping every
//! product (bench/results/training_kernels.json).
//!
//! Parameters are flat: `W` (`4H × I`, row-major), `U` (`4H × H`), `b`
//! (`4H`), the gates in the order input, forget, cell, output. Step `t`
//! of row `r`: `z = W x + U h + b`, `i, f, o = σ(z)`, `g = tanh(z)`,
//! `c' = f ⊙ c + i ⊙ g`, `h' = o ⊙ tanh(c')`.

use serde::{Deserialize, Serialize};

use super::dense::{self, sgemm, Kernel};
use super::mlp::tanh;
use dvg_sim::rng::SplitMix64;

fn sigmoid(x: f32) -> f32 {
    0.5 * (1.0 + tanh(0.5 * x))
}

/// One LSTM layer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Lstm {
    pub inputs: usize,
    pub hidden: usize,
    pub params: Vec<f32>,
}

/// What a forward pass over `steps × rows` kept for the backward pass.
pub struct LstmTape {
    pub steps: usize,
    pub rows: usize,
    /// Inputs, `steps × rows × I`.
    x: Vec<f32>,
    /// The state entering each step (zero at an episode start), `steps ×
    /// rows × H` each.
    h_in: Vec<f32>,
    c_in: Vec<f32>,
    /// Gates after their activations, `steps × rows × 4H`.
    gates: Vec<f32>,
    /// Cell state after each step, `steps × rows × H`.
    c_out: Vec<f32>,
    /// Outputs `h` after each step, `steps × rows × H`.
    pub h: Vec<f32>,
    starts: Vec<bool>,
}

impl LstmTape {
    /// The state after the last step, `(h, c)`, `rows × H` each (what the
    /// next sequence starts from).
    pub fn last_state(&self) -> (Vec<f32>, Vec<f32>) {
        let n = self.h.len() / self.steps.max(1);
        let from = self.h.len().saturating_sub(n);
        (self.h[from..].to_vec(), self.c_out[from..].to_vec())
    }
}

impl Lstm {
    /// Glorot-uniform weights, zero biases but the forget gate's at 1 (so
    /// a fresh layer remembers, the usual initialisation).
    pub fn new(inputs: usize, hidden: usize, seed: u64) -> Self {
        let mut rng = SplitMix64(seed);
        let g = 4 * hidden;
        let limit_w = (6.0 / (inputs + g) as f32).sqrt();
        let limit_u = (6.0 / (hidden + g) as f32).sqrt();
        let mut params: Vec<f32> = (0..g * inputs).map(|_| rng.symmetric() * limit_w).collect();
        params.extend((0..g * hidden).map(|_| rng.symmetric() * limit_u));
        params.extend((0..g).map(|k| f32::from(u8::from(k / hidden == 1))));
        Lstm {
            inputs,
            hidden,
            params,
        }
    }

    /// The parameter count of its shape (`4H·(I + H + 1)`).
    pub fn expected_params(&self) -> usize {
        4 * self.hidden * (self.inputs + self.hidden + 1)
    }

    /// The layer that takes unscaled inputs: input `k`'s weights
    /// multiplied by `scales[k]`.
    pub fn fold_input_scales(&self, scales: &[f32]) -> Lstm {
        let mut out = self.clone();
        for row in out.params[..4 * self.hidden * self.inputs].chunks_exact_mut(self.inputs) {
            for (w, s) in row.iter_mut().zip(scales) {
                *w *= s;
            }
        }
        out
    }

    fn split(&self) -> (&[f32], &[f32], &[f32]) {
        let g = 4 * self.hidden;
        let (w, rest) = self.params.split_at(g * self.inputs);
        let (u, b) = rest.split_at(g * self.hidden);
        (w, u, b)
    }

    /// Runs `steps` steps over `rows` sequences: `x` is `steps × rows ×
    /// I`, `(h0, c0)` the state before the first step (`rows × H`), and
    /// `starts[t·rows + r]` says row `r` begins an episode at step `t`
    /// (its state is zeroed first).
    pub fn forward(
        &self,
        x: &[f32],
        h0: &[f32],
        c0: &[f32],
        starts: &[bool],
        steps: usize,
        rows: usize,
    ) -> LstmTape {
        let (i_n, h_n) = (self.inputs, self.hidden);
        let g_n = 4 * h_n;
        let (w, u, b) = self.split();
        let mut tape = LstmTape {
            steps,
            rows,
            x: x.to_vec(),
            h_in: vec![0.0; steps * rows * h_n],
            c_in: vec![0.0; steps * rows * h_n],
            gates: vec![0.0; steps * rows * g_n],
            c_out: vec![0.0; steps * rows * h_n],
            h: vec![0.0; steps * rows * h_n],
            starts: starts.to_vec(),
        };
        // The input part of every step's gates at once, z = b + x·Wᵀ
        // (`steps·rows × 4H`): it does not depend on the recurrence, and
        // one product packs W once instead of once a step.
        for row in tape.gates.chunks_exact_mut(g_n) {
            row.copy_from_slice(b);
        }
        let all = steps * rows;
        dense::forward(
            Kernel::for_shape(all, g_n),
            x,
            all,
            i_n,
            w,
            g_n,
            &mut tape.gates,
        );
        // Uᵀ (H × 4H) row-major for the steps' h·Uᵀ when sgemm computes
        // them: sgemm packs its right operand on every call, and packing
        // reads the stored U (4H × H) with a stride of H per element,
        // Uᵀ contiguously; transposed once, the copy serves every step
        // (packing only copies, so the products are bit for bit the same).
        let recurrent = Kernel::for_shape(rows, g_n);
        let u_t = (recurrent == Kernel::Sgemm && steps > 1).then(|| transpose(u, g_n, h_n));
        let (mut h, mut c) = (h0.to_vec(), c0.to_vec());
        for t in 0..steps {
            for r in 0..rows {
                if starts[t * rows + r] {
                    h[r * h_n..][..h_n].fill(0.0);
                    c[r * h_n..][..h_n].fill(0.0);
                }
            }
            tape.h_in[t * rows * h_n..][..rows * h_n].copy_from_slice(&h);
            tape.c_in[t * rows * h_n..][..rows * h_n].copy_from_slice(&c);
            let z = &mut tape.gates[t * rows * g_n..][..rows * g_n];
            // z (rows × 4H) += h (rows × H) · Uᵀ; row by row when
            // evaluation steps one episode (`rows` 1): the LSTM never
            // splits a batch by rows.
            match &u_t {
                Some(u_t) => sgemm(
                    rows,
                    h_n,
                    g_n,
                    (&h, h_n as isize, 1),
                    (u_t, g_n as isize, 1),
                    1.0,
                    (z, g_n as isize),
                ),
                None => dense::forward(recurrent, &h, rows, h_n, u, g_n, z),
            }
            for r in 0..rows {
                let zr = &mut z[r * g_n..][..g_n];
                for k in 0..h_n {
                    let (ig, fg) = (sigmoid(zr[k]), sigmoid(zr[h_n + k]));
                    let (gg, og) = (tanh(zr[2 * h_n + k]), sigmoid(zr[3 * h_n + k]));
                    zr[k] = ig;
                    zr[h_n + k] = fg;
                    zr[2 * h_n + k] = gg;
                    zr[3 * h_n + k] = og;
                    let cn = fg * c[r * h_n + k] + ig * gg;
                    c[r * h_n + k] = cn;
                    h[r * h_n + k] = og * tanh(cn);
                }
            }
            tape.c_out[t * rows * h_n..][..rows * h_n].copy_from_slice(&c);
            tape.h[t * rows * h_n..][..rows * h_n].copy_from_slice(&h);
        }
        tape
    }

    /// Gradients of `Σ dL/dh · h` over every step's output: with respect
    /// to the parameters, and to the inputs (`steps × rows × I`). `dh` is
    /// `steps × rows × H`. Nothing flows into `(h0, c0)` or across an
    /// episode start.
    pub fn backward(&self, tape: &LstmTape, dh: &[f32]) -> (Vec<f32>, Vec<f32>) {
        let (i_n, h_n) = (self.inputs, self.hidden);
        let g_n = 4 * h_n;
        let (steps, rows) = (tape.steps, tape.rows);
        let (w, u, _) = self.split();
        let mut grad = vec![0.0f32; self.params.len()];
        let mut dx = vec![0.0f32; steps * rows * i_n];
        let mut dh_next = vec![0.0f32; rows * h_n];
        let mut dc_next = vec![0.0f32; rows * h_n];
        // Every step's gate gradients, `steps × rows × 4H`: the
        // recurrence needs only dz·U inside the loop; the weight and input
        // gradients are one product each over all steps after it.
        let mut dz_all = vec![0.0f32; steps * rows * g_n];
        for t in (0..steps).rev() {
            let gates = &tape.gates[t * rows * g_n..][..rows * g_n];
            let dz = &mut dz_all[t * rows * g_n..][..rows * g_n];
            for r in 0..rows {
                for k in 0..h_n {
                    let at = (t * rows + r) * h_n + k;
                    let gr = &gates[r * g_n..][..g_n];
                    let (ig, fg, gg, og) = (gr[k], gr[h_n + k], gr[2 * h_n + k], gr[3 * h_n + k]);
                    let tc = tanh(tape.c_out[at]);
                    let dht = dh[at] + dh_next[r * h_n + k];
                    let dct = dc_next[r * h_n + k] + dht * og * (1.0 - tc * tc);
                    let dzr = &mut dz[r * g_n..][..g_n];
                    dzr[k] = dct * gg * ig * (1.0 - ig);
                    dzr[h_n + k] = dct * tape.c_in[at] * fg * (1.0 - fg);
                    dzr[2 * h_n + k] = dct * ig * (1.0 - gg * gg);
                    dzr[3 * h_n + k] = dht * tc * og * (1.0 - og);
                    dc_next[r * h_n + k] = dct * fg;
                }
            }
            // dh_prev (rows × H) = dz · U.
            dense::input_grad(Kernel::Sgemm, dz, u, rows, h_n, g_n, &mut dh_next);
            // An episode start zeroed the state: nothing flows back past it.
            for r in 0..rows {
                if tape.starts[t * rows + r] {
                    dh_next[r * h_n..][..h_n].fill(0.0);
                    dc_next[r * h_n..][..h_n].fill(0.0);
                }
            }
        }
        let all = steps * rows;
        let kernel = Kernel::for_shape(all, g_n);
        let (gw, rest) = grad.split_at_mut(g_n * i_n);
        let (gu, gb) = rest.split_at_mut(g_n * h_n);
        // dW (4H × I) = dzᵀ · x; dU = dzᵀ · h_in; db = Σ dz; dx = dz · W,
        // each over every step and row.
        dense::weight_grad(kernel, &dz_all, &tape.x, all, i_n, g_n, gw);
        dense::weight_grad(kernel, &dz_all, &tape.h_in, all, h_n, g_n, gu);
        for row in dz_all.chunks_exact(g_n) {
            for (g, d) in gb.iter_mut().zip(row) {
                *g += d;
            }
        }
        dense::input_grad(kernel, &dz_all, w, all, i_n, g_n, &mut dx);
        (grad, dx)
    }
}

/// `m` (`rows × cols`, row-major) transposed: `cols × rows`, row-major.
fn transpose(m: &[f32], rows: usize, cols: usize) -> Vec<f32> {
    let mut t = vec![0.0f32; rows * cols];
    for (r, row) in m.chunks_exact(cols).enumerate().take(rows) {
        for (c, &v) in row.iter().enumerate() {
            t[c * rows + r] = v;
        }
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The backward pass against central finite differences (in f64 of
    /// the loss), for every parameter and input, over sequences with an
    /// episode start inside one of them and a non-zero initial state; a
    /// planted error (gradient flowing across the start) is caught.
    #[test]
    fn backward_matches_finite_differences() {
        let (i_n, h_n, steps, rows) = (3, 4, 5, 2);
        let mut net = Lstm::new(i_n, h_n, 7);
        // Non-zero biases, so every gate's derivative is exercised.
        let nb = 4 * h_n;
        let len = net.params.len();
        for (k, p) in net.params[len - nb..].iter_mut().enumerate() {
            *p += ((k * 5 % 7) as f32 - 3.0) * 0.2;
        }
        let x: Vec<f32> = (0..steps * rows * i_n)
            .map(|k| ((k * 37 % 11) as f32 - 5.0) * 0.3)
            .collect();
        let h0: Vec<f32> = (0..rows * h_n).map(|k| (k as f32 - 3.5) * 0.1).collect();
        let c0: Vec<f32> = (0..rows * h_n).map(|k| (3.0 - k as f32) * 0.2).collect();
        let mut starts = vec![false; steps * rows];
        starts[3 * rows + 1] = true;
        let w: Vec<f32> = (0..steps * rows * h_n)
            .map(|k| ((k * 13 % 7) as f32 - 3.0) * 0.5)
            .collect();
        // L = Σ w ⊙ h, so dL/dh = w.
        let loss = |net: &Lstm, x: &[f32]| -> f64 {
            let t = net.forward(x, &h0, &c0, &starts, steps, rows);
            t.h.iter()
                .zip(&w)
                .map(|(h, w)| f64::from(*h) * f64::from(*w))
                .sum()
        };
        let tape = net.forward(&x, &h0, &c0, &starts, steps, rows);
        let (grad, dx) = net.backward(&tape, &w);
        let eps = 1e-2f32;
        let close = |fd: f64, g: f64| (fd - g).abs() <= 2e-3 + 1e-2 * fd.abs();
        for (p, &g) in grad.iter().enumerate() {
            let (mut plus, mut minus) = (net.clone(), net.clone());
            plus.params[p] += eps;
            minus.params[p] -= eps;
            let fd = (loss(&plus, &x) - loss(&minus, &x)) / (2.0 * f64::from(eps));
            let g = f64::from(g);
            assert!(
                close(fd, g),
                "parameter {p}: backward {g}, finite difference {fd}"
            );
        }
        for (k, &g) in dx.iter().enumerate() {
            let (mut plus, mut minus) = (x.clone(), x.clone());
            plus[k] += eps;
            minus[k] -= eps;
            let fd = (loss(&net, &plus) - loss(&net, &minus)) / (2.0 * f64::from(eps));
            let g = f64::from(g);
            assert!(
                close(fd, g),
                "input {k}: backward {g}, finite difference {fd}"
            );
        }
        // An input of row 1 before its episode start changes nothing after it.
        let before = 2 * rows * i_n + i_n;
        assert!(tape.starts[3 * rows + 1]);
        let mut moved = x.clone();
        moved[before] += 0.5;
        let t2 = net.forward(&moved, &h0, &c0, &starts, steps, rows);
        for t in 3..steps {
            let at = (t * rows + 1) * h_n;
            assert_eq!(tape.h[at..at + h_n], t2.h[at..at + h_n], "step {t}");
        }
        // The planted error: without the start, the gradient of that input
        // reads the later steps, which the finite difference does not.
        let no_start = LstmTape {
            starts: vec![false; steps * rows],
            ..net.forward(&x, &h0, &c0, &starts, steps, rows)
        };
        let (_, wrong) = net.backward(&no_start, &w);
        let (mut plus, mut minus) = (x.clone(), x.clone());
        plus[before] += eps;
        minus[before] -= eps;
        let fd = (loss(&net, &plus) - loss(&net, &minus)) / (2.0 * f64::from(eps));
        assert!(
            !close(fd, f64::from(wrong[before])),
            "the planted error went unseen"
        );
    }

    /// The state after the last step is the last step's output.
    /// A sequence run at once (its input part in one product, Uᵀ
    /// transposed once) equals the same sequence stepped one call at a
    /// time with the state carried by hand, bit for bit: sgemm's products
    /// per element do not depend on how many rows a call has, and packing
    /// only copies. Rows above the row-wise limit, so sgemm runs both.
    #[test]
    fn a_sequence_equals_its_steps_one_at_a_time() {
        let (i_n, h_n, steps, rows) = (5, 16, 6, 8);
        let net = Lstm::new(i_n, h_n, 3);
        let x: Vec<f32> = (0..steps * rows * i_n)
            .map(|k| ((k * 53 % 17) as f32 - 8.0) * 0.15)
            .collect();
        let mut starts = vec![false; steps * rows];
        starts[2 * rows + 3] = true;
        starts[4 * rows] = true;
        let h0: Vec<f32> = (0..rows * h_n)
            .map(|k| ((k % 7) as f32 - 3.0) * 0.1)
            .collect();
        let c0: Vec<f32> = (0..rows * h_n)
            .map(|k| ((k % 5) as f32 - 2.0) * 0.2)
            .collect();
        let whole = net.forward(&x, &h0, &c0, &starts, steps, rows);
        let (mut h, mut c) = (h0.clone(), c0.clone());
        for t in 0..steps {
            let xt = &x[t * rows * i_n..][..rows * i_n];
            let one = net.forward(xt, &h, &c, &starts[t * rows..][..rows], 1, rows);
            assert_eq!(one.h, whole.h[t * rows * h_n..][..rows * h_n], "step {t}");
            (h, c) = one.last_state();
        }
        assert_eq!((h, c), whole.last_state());
    }

    #[test]
    fn the_last_state_is_the_last_output() {
        let net = Lstm::new(2, 3, 1);
        let x = vec![0.5f32; 4 * 2 * 2];
        let z = vec![0.0f32; 2 * 3];
        let t = net.forward(&x, &z, &z, &[false; 8], 4, 2);
        let (h, c) = t.last_state();
        assert_eq!(h, t.h[3 * 2 * 3..]);
        assert_eq!(c.len(), 6);
    }
}
