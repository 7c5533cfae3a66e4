//! The training network: a tanh MLP with flat parameters, batched forward
//! and backward over `matrixmultiply`'s sgemm (row by row for narrow
//! layers, [`crate::dense`]), AdamW and global-norm
//! clipping, split across threads by rows.
//!
//! Why hand-written over a GEMM crate and not candle: on this machine
//! (2 cores, AVX2) one training step of a 32→128→128→4 tanh MLP on 4096
//! rows (forward + backward + AdamW) took 61 ms with candle 0.11 and 33 ms
//! with a small sgemm MLP, 13 ms once `f32::tanh` (≈ 20 ns an element, the
//! largest cost) is replaced by a rational approximation (docs/design.md, "Training"); our
//! own measurement of the real step is `cargo run --release -p dvg-bench
//! --bin train_step` (bench/results/train_step.json, exact vs rational
//! tanh, one and two threads). The approximation [`tanh`] is within
//! 5·10⁻⁷ of `f32::tanh` everywhere (a few ulp near ±1; tested), so the trained network's
//! forward pass equals the compiler's float reference
//! ([`dvgc::quant::FloatMlp`], which the blob is quantised from) within
//! [`FORWARD_TOLERANCE`] per output.

use dvg_runtime::mlp::Activation;
use serde::{Deserialize, Serialize};

use dvgc::quant::{FloatLayer, FloatMlp, SplitMix64};

use crate::dense::{self, Kernel};

/// Largest difference between [`Mlp::forward`] and the float reference on
/// the same parameters, per output, for inputs of magnitude ≤ 10 and
/// 2 × 128 hidden units (tested in `tests/train.rs`).
pub const FORWARD_TOLERANCE: f32 = 1e-4;

/// A rational approximation of tanh (a [13/6] minimax fit, clamped where
/// it reaches ±1 in f32): vectorises, unlike `f32::tanh`.
#[inline]
pub fn tanh(x: f32) -> f32 {
    const CLAMP: f32 = 7.905_311;
    let x = x.clamp(-CLAMP, CLAMP);
    let x2 = x * x;
    let mut p = -2.760_768_5e-16_f32;
    p = p * x2 + 2.000_188e-13;
    p = p * x2 - 8.604_672e-11;
    p = p * x2 + 5.122_297e-8;
    p = p * x2 + 1.485_722_4e-5;
    p = p * x2 + 6.372_619_3e-4;
    p = p * x2 + 4.893_524_6e-3;
    p *= x;
    let mut q = 1.198_258_4e-6_f32;
    q = q * x2 + 1.185_347_1e-4;
    q = q * x2 + 2.268_434_6e-3;
    q = q * x2 + 4.893_525e-3;
    p / q
}

/// An MLP `sizes[0] → … → sizes[last]`, tanh hidden layers, linear output.
/// Parameters are flat: per layer the weights (`outputs × inputs`,
/// row-major, as [`FloatMlp`]) then the biases.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mlp {
    pub sizes: Vec<usize>,
    pub params: Vec<f32>,
}

/// Activations of one forward pass, kept for the backward pass: `acts[0]`
/// the input, `acts[k]` the output of layer `k` (post-activation).
#[derive(Clone, Debug, Default)]
pub struct Tape {
    pub rows: usize,
    pub acts: Vec<Vec<f32>>,
}

impl Tape {
    /// The network's outputs (`rows × outputs`).
    pub fn output(&self) -> &[f32] {
        self.acts.last().map_or(&[], |a| a.as_slice())
    }
}

impl Mlp {
    /// Orthogonal-free, uniform ±√(6/(in+out)) (Glorot) initialisation,
    /// zero biases; the last layer scaled by `out_gain` (small for actors,
    /// so initial policies are near uniform).
    pub fn new(sizes: &[usize], out_gain: f32, seed: u64) -> Self {
        let mut rng = SplitMix64(seed);
        let mut params = Vec::new();
        for (k, w) in sizes.windows(2).enumerate() {
            let (i, o) = (w[0], w[1]);
            let mut limit = (6.0 / (i + o) as f32).sqrt();
            if k + 2 == sizes.len() {
                limit *= out_gain;
            }
            params.extend((0..i * o).map(|_| rng.symmetric() * limit));
            params.extend(std::iter::repeat_n(0.0, o));
        }
        Mlp {
            sizes: sizes.to_vec(),
            params,
        }
    }

    pub fn inputs(&self) -> usize {
        self.sizes[0]
    }

    /// The last layer's bias of output `j` (`None` past the outputs).
    pub fn output_bias_mut(&mut self, j: usize) -> Option<&mut f32> {
        let k = self.layers().checked_sub(1)?;
        let (i, o) = (self.sizes[k], self.sizes[k + 1]);
        if j >= o {
            return None;
        }
        let at = self.offset(k) + i * o + j;
        self.params.get_mut(at)
    }

    pub fn outputs(&self) -> usize {
        *self.sizes.last().unwrap_or(&0)
    }

    fn layers(&self) -> usize {
        self.sizes.len() - 1
    }

    /// Offset of layer `k`'s weights in [`Mlp::params`].
    fn offset(&self, k: usize) -> usize {
        self.sizes
            .windows(2)
            .take(k)
            .map(|w| w[0] * w[1] + w[1])
            .sum()
    }

    /// Forward pass over `rows` inputs (`x`: rows × inputs), single thread.
    /// A single-output layer is computed row by row, the others by sgemm
    /// ([`Kernel::for_outputs`]): the choice never depends on `rows`, so a
    /// batch split over threads computes every row as the whole batch
    /// would.
    pub fn forward(&self, x: &[f32], rows: usize) -> Tape {
        self.forward_by(x, rows, Kernel::for_outputs)
    }

    /// The outputs at one input row, every layer row by row: with one row
    /// sgemm packs the whole weight matrix to use it once, and row by row
    /// is 4–6× faster on 9- to 512-wide layers (bench/train_step,
    /// `narrow_layers`). What evaluation and the executive's oracle call,
    /// one state at a time; equal to [`Mlp::forward`] up to the order of
    /// the f32 sums.
    pub fn forward_row(&self, x: &[f32]) -> Vec<f32> {
        self.forward_by(x, 1, |_| Kernel::RowWise)
            .acts
            .pop()
            .unwrap_or_default()
    }

    fn forward_by(&self, x: &[f32], rows: usize, kernel: impl Fn(usize) -> Kernel) -> Tape {
        let mut acts = Vec::with_capacity(self.sizes.len());
        acts.push(x.to_vec());
        for k in 0..self.layers() {
            let (i, o) = (self.sizes[k], self.sizes[k + 1]);
            let off = self.offset(k);
            let (w, b) = (
                &self.params[off..off + i * o],
                &self.params[off + i * o..off + i * o + o],
            );
            let mut y = vec![0.0f32; rows * o];
            for r in y.chunks_exact_mut(o) {
                r.copy_from_slice(b);
            }
            // y (rows×o) += x (rows×i) · Wᵀ (i×o).
            dense::forward(kernel(o), &acts[k], rows, i, w, o, &mut y);
            if k + 1 < self.layers() {
                y.iter_mut().for_each(|v| *v = tanh(*v));
            }
            acts.push(y);
        }
        Tape { rows, acts }
    }

    /// Forward pass split by rows over `threads` threads.
    pub fn forward_par(&self, x: &[f32], rows: usize, threads: usize) -> Vec<f32> {
        let chunk_rows = rows.div_ceil(threads.max(1)).max(1);
        let i = self.inputs();
        let parts: Vec<Vec<f32>> = std::thread::scope(|s| {
            let handles: Vec<_> = x
                .chunks(chunk_rows * i)
                .map(|xs| {
                    s.spawn(move || {
                        self.forward(xs, xs.len() / i)
                            .acts
                            .pop()
                            .unwrap_or_default()
                    })
                })
                .collect();
            handles.into_iter().map(join).collect()
        });
        parts.concat()
    }

    /// Gradient of `Σ_rows dL/dy · y` with respect to the parameters,
    /// given the tape of a forward pass and `dy` (rows × outputs).
    pub fn backward(&self, tape: &Tape, dy: &[f32]) -> Vec<f32> {
        self.backward_to(tape, dy, false).0
    }

    /// [`Mlp::backward`], and the gradient with respect to the inputs
    /// (rows × inputs): what a trunk below the network (PPO-LSTM's LSTM)
    /// back-propagates.
    pub fn backward_with_input(&self, tape: &Tape, dy: &[f32]) -> (Vec<f32>, Vec<f32>) {
        self.backward_to(tape, dy, true)
    }

    fn backward_to(&self, tape: &Tape, dy: &[f32], to_input: bool) -> (Vec<f32>, Vec<f32>) {
        let mut grad = vec![0.0f32; self.params.len()];
        let rows = tape.rows;
        let mut delta = dy.to_vec();
        for k in (0..self.layers()).rev() {
            let (i, o) = (self.sizes[k], self.sizes[k + 1]);
            let off = self.offset(k);
            let input = &tape.acts[k];
            let kernel = Kernel::for_outputs(o);
            // dW (o×i) = δᵀ (o×rows) · x (rows×i); db = Σ_rows δ.
            let (gw, gb) = grad[off..off + i * o + o].split_at_mut(i * o);
            dense::weight_grad(kernel, &delta, input, rows, i, o, gw);
            for r in delta.chunks_exact(o) {
                for (g, d) in gb.iter_mut().zip(r) {
                    *g += d;
                }
            }
            if k == 0 && !to_input {
                return (grad, Vec::new());
            }
            // δ_prev (rows×i) = δ (rows×o) · W (o×i), times tanh' below
            // the first layer (the input is not an activation).
            let w = &self.params[off..off + i * o];
            let mut prev = vec![0.0f32; rows * i];
            dense::input_grad(kernel, &delta, w, rows, i, o, &mut prev);
            if k == 0 {
                return (grad, prev);
            }
            for (p, h) in prev.iter_mut().zip(input) {
                *p *= 1.0 - h * h;
            }
            delta = prev;
        }
        (grad, Vec::new())
    }

    /// The network that takes unscaled inputs: the first layer's weight
    /// of input `k` multiplied by `scales[k]` (inputs past `scales` keep
    /// theirs).
    pub fn fold_input_scales(&self, scales: &[f32]) -> Mlp {
        let mut m = self.clone();
        let (i, o) = (self.sizes[0], self.sizes[1]);
        for row in m.params[..i * o].chunks_exact_mut(i) {
            for (w, s) in row.iter_mut().zip(scales) {
                *w *= s;
            }
        }
        m
    }

    /// The network with one more input, at `at` (`at ≤ inputs`), whose
    /// weights are all zero: on inputs with that entry dropped it gives
    /// the same outputs (an older checkpoint read by a DVG with a node
    /// more, see [`crate::Checkpoint::from_json`]). `None` when the
    /// parameters do not fill the sizes or `at` is past the inputs.
    pub fn with_zero_input(&self, at: usize) -> Option<Mlp> {
        let (&i, &o) = (self.sizes.first()?, self.sizes.get(1)?);
        if at > i || self.params.len() < i * o {
            return None;
        }
        let mut params = Vec::with_capacity(self.params.len() + o);
        for row in self.params[..i * o].chunks_exact(i) {
            params.extend_from_slice(&row[..at]);
            params.push(0.0);
            params.extend_from_slice(&row[at..]);
        }
        params.extend_from_slice(&self.params[i * o..]);
        let mut sizes = self.sizes.clone();
        sizes[0] = i + 1;
        Some(Mlp { sizes, params })
    }

    /// The same network as the compiler's float reference.
    pub fn to_float(&self) -> FloatMlp {
        let layers = (0..self.layers())
            .map(|k| {
                let (i, o) = (self.sizes[k], self.sizes[k + 1]);
                let off = self.offset(k);
                FloatLayer {
                    inputs: i,
                    outputs: o,
                    weights: self.params[off..off + i * o].to_vec(),
                    bias: self.params[off + i * o..off + i * o + o].to_vec(),
                    activation: if k + 1 < self.layers() {
                        Activation::Tanh
                    } else {
                        Activation::Linear
                    },
                }
            })
            .collect();
        FloatMlp { layers }
    }
}

/// A worker's result; a worker that panicked panics the caller with the
/// worker's message, so a crash is never taken for an empty result.
fn join<T>(handle: std::thread::ScopedJoinHandle<'_, T>) -> T {
    match handle.join() {
        Ok(v) => v,
        Err(panic) => std::panic::resume_unwind(panic),
    }
}

/// Runs `f(rows_start, rows_end)` on `threads` threads over `rows` rows and
/// sums the gradients they return.
pub fn par_grad(
    rows: usize,
    threads: usize,
    f: impl Fn(usize, usize) -> (Vec<f32>, f64) + Sync,
) -> (Vec<f32>, f64) {
    let chunk = rows.div_ceil(threads.max(1)).max(1);
    let parts: Vec<(Vec<f32>, f64)> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..rows)
            .step_by(chunk)
            .map(|a| {
                let f = &f;
                s.spawn(move || f(a, (a + chunk).min(rows)))
            })
            .collect();
        handles.into_iter().map(join).collect()
    });
    let mut it = parts.into_iter();
    let (mut g, mut loss) = it.next().unwrap_or_default();
    for (p, l) in it {
        for (a, b) in g.iter_mut().zip(p) {
            *a += b;
        }
        loss += l;
    }
    (g, loss)
}

/// AdamW's settings. The defaults are optax's `adamw` (β₁ 0.9, β₂ 0.999,
/// weight decay 10⁻⁴) with the authors' ε = 10⁻⁵ (optax's is 10⁻⁸), a
/// learning rate of 10⁻³ and the gradient's global norm clipped at 0.5.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AdamWConfig {
    pub lr: f32,
    pub beta1: f32,
    pub beta2: f32,
    pub eps: f32,
    pub weight_decay: f32,
    /// The gradient is scaled down to this global norm before the update.
    pub max_grad_norm: f32,
}

impl Default for AdamWConfig {
    fn default() -> Self {
        AdamWConfig {
            lr: 1e-3,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-5,
            weight_decay: 1e-4,
            max_grad_norm: 0.5,
        }
    }
}

/// AdamW (decoupled weight decay) after clipping the gradient's global
/// norm.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct AdamW {
    pub config: AdamWConfig,
    m: Vec<f32>,
    v: Vec<f32>,
    t: i32,
}

impl AdamW {
    pub fn new(params: usize, config: AdamWConfig) -> Self {
        AdamW {
            config,
            m: vec![0.0; params],
            v: vec![0.0; params],
            t: 0,
        }
    }

    /// One update; returns the gradient norm before clipping.
    pub fn step(&mut self, params: &mut [f32], grad: &[f32]) -> f32 {
        let AdamWConfig {
            lr,
            beta1: b1,
            beta2: b2,
            eps,
            weight_decay,
            max_grad_norm,
        } = self.config;
        let norm = grad.iter().map(|g| g * g).sum::<f32>().sqrt();
        let scale = if norm > max_grad_norm && norm > 0.0 {
            max_grad_norm / norm
        } else {
            1.0
        };
        self.t += 1;
        let c1 = 1.0 - b1.powi(self.t);
        let c2 = 1.0 - b2.powi(self.t);
        for k in 0..params.len() {
            let g = grad[k] * scale;
            self.m[k] = b1 * self.m[k] + (1.0 - b1) * g;
            self.v[k] = b2 * self.v[k] + (1.0 - b2) * g * g;
            let update = (self.m[k] / c1) / ((self.v[k] / c2).sqrt() + eps);
            params[k] -= lr * (update + weight_decay * params[k]);
        }
        norm
    }
}
