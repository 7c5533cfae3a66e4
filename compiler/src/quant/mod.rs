//! Float MLPs and their quantisation for the runtime's integer-only kernel
//! (`dvg_runtime::mlp`, which says why int16 activations): per-output-
//! channel symmetric int8 weights, int32 biases, symmetric int16
//! activation codes (zero point 0), int32 multiplier + shift
//! requantisation, tanh by a 257-entry int16 table (scale fixed by
//! calibration), ReLU by a clamp. [`QuantMlp::error_bound`] derives, for an
//! input, how far the quantised outputs can be from the float reference
//! from the quantisation steps alone.

use dvg_runtime::mlp::{forward_logits, Activation, QLayer, CODE_MAX};

/// The last (linear) layer's output step is its calibrated int8-sized
/// step (max |output| / 127) / 2^16.
pub const WIDE_BITS: i32 = 16;

/// Widest layer the host-side forward pass supports.
pub const MAX_WIDTH: usize = 1024;

/// A float layer: `y = act(W x + b)`, `W` row-major `outputs × inputs`.
#[derive(Clone, Debug, PartialEq)]
pub struct FloatLayer {
    pub inputs: usize,
    pub outputs: usize,
    pub weights: Vec<f32>,
    pub bias: Vec<f32>,
    pub activation: Activation,
}

/// The float reference network.
#[derive(Clone, Debug, PartialEq)]
pub struct FloatMlp {
    pub layers: Vec<FloatLayer>,
}

pub use dvg_sim::rng::SplitMix64;

fn act(a: Activation, x: f32) -> f32 {
    match a {
        Activation::Linear => x,
        Activation::Relu => x.max(0.0),
        Activation::Tanh => x.tanh(),
    }
}

impl FloatMlp {
    /// Layers of the given widths (`sizes[0]` inputs), hidden layers with
    /// `hidden`, the last linear; weights uniform in ±gain/√inputs.
    pub fn random(sizes: &[usize], hidden: Activation, gain: f32, seed: u64) -> Self {
        let mut rng = SplitMix64(seed);
        let layers = sizes
            .windows(2)
            .enumerate()
            .map(|(k, w)| {
                let (i, o) = (w[0], w[1]);
                let limit = gain / (i as f32).sqrt();
                FloatLayer {
                    inputs: i,
                    outputs: o,
                    weights: (0..i * o).map(|_| rng.symmetric() * limit).collect(),
                    bias: (0..o).map(|_| rng.symmetric() * 0.1).collect(),
                    activation: if k + 2 == sizes.len() {
                        Activation::Linear
                    } else {
                        hidden
                    },
                }
            })
            .collect();
        FloatMlp { layers }
    }

    /// Every layer's pre-activations and outputs for one input.
    pub fn trace(&self, x: &[f32]) -> Vec<(Vec<f32>, Vec<f32>)> {
        let mut cur = x.to_vec();
        let mut out = Vec::with_capacity(self.layers.len());
        for l in &self.layers {
            let pre: Vec<f32> = (0..l.outputs)
                .map(|o| {
                    let row = &l.weights[o * l.inputs..(o + 1) * l.inputs];
                    row.iter().zip(&cur).map(|(w, x)| w * x).sum::<f32>() + l.bias[o]
                })
                .collect();
            let post: Vec<f32> = pre.iter().map(|&p| act(l.activation, p)).collect();
            cur = post.clone();
            out.push((pre, post));
        }
        out
    }

    pub fn forward(&self, x: &[f32]) -> Vec<f32> {
        self.trace(x).pop().map(|(_, y)| y).unwrap_or_default()
    }

    pub fn parameters(&self) -> usize {
        self.layers
            .iter()
            .map(|l| l.weights.len() + l.bias.len())
            .sum()
    }
}

/// One quantised layer's owned tables (little-endian, as in the blob).
#[derive(Clone, Debug, PartialEq)]
pub struct QuantLayer {
    pub inputs: u16,
    pub outputs: u16,
    pub activation: Activation,
    pub weights: Vec<u8>,
    pub bias: Vec<u8>,
    pub multiplier: Vec<u8>,
    pub shift: Vec<u8>,
    pub table: Vec<u8>,
    /// Per-output-channel weight scales.
    pub weight_scale: Vec<f32>,
    /// Scale of the requantised pre-activation code.
    pub pre_scale: f32,
    /// Pre-activation step between table entries (tanh layers).
    pub table_step: f32,
    /// Scale of the layer's output codes.
    pub out_scale: f32,
}

/// A quantised network with its input and output quantisation.
#[derive(Clone, Debug, PartialEq)]
pub struct QuantMlp {
    pub input_scale: f32,
    pub layers: Vec<QuantLayer>,
}

/// `m · 2^(shift − 31) = real`, `m` in [2³⁰, 2³¹) (TFLite's QuantizeMultiplier).
pub fn quantize_multiplier(real: f64) -> (i32, i8) {
    if real <= 0.0 || !real.is_finite() {
        return (0, 0);
    }
    let mut e = real.log2().floor() as i32 + 1;
    let mut m = (real / 2f64.powi(e) * (1u64 << 31) as f64).round() as i64;
    if m == 1i64 << 31 {
        m /= 2;
        e += 1;
    }
    let e = e.clamp(-31, 30);
    (m as i32, e as i8)
}

fn le32(xs: impl IntoIterator<Item = i32>) -> Vec<u8> {
    xs.into_iter().flat_map(i32::to_le_bytes).collect()
}

/// Largest |tanh pre-activation| the table covers: beyond 4, tanh is within
/// 7e-4 of ±1 (the error bound accounts for the cut), and a narrower range
/// gives a finer table.
const TANH_RANGE: f32 = 4.0;

/// Largest code as a float.
const CODE: f32 = CODE_MAX as f32;

/// Bias codes are clamped to ±2³⁰ so that with the products' sum (below
/// 2³⁰, see `dvg_runtime::mlp`) the int32 accumulator cannot wrap.
const BIAS_LIMIT: i64 = 1 << 30;

/// Quantises `net`, calibrating activation ranges on `calibration` inputs.
pub fn quantize(net: &FloatMlp, calibration: &[Vec<f32>]) -> QuantMlp {
    let traces: Vec<_> = calibration.iter().map(|x| net.trace(x)).collect();
    let max_in = calibration
        .iter()
        .flatten()
        .fold(0.0f32, |m, x| m.max(x.abs()));
    let input_scale = (max_in / CODE).max(1e-8);
    let mut in_scale = input_scale;
    let mut layers = Vec::new();
    for (k, l) in net.layers.iter().enumerate() {
        let max_pre = traces
            .iter()
            .flat_map(|t| t[k].0.iter().map(|p| p.abs()))
            .fold(0.0f32, f32::max);
        let max_post = traces
            .iter()
            .flat_map(|t| t[k].1.iter().copied())
            .fold(0.0f32, f32::max);
        let last = k + 1 == net.layers.len();
        // Scale of the requantised pre-activation code: the last layer
        // writes int32 codes 2^16 finer than an int8 step of its range (no
        // clamp); a tanh layer's code is in table steps with 8 fraction
        // bits for the interpolation.
        let table_step = max_pre.clamp(1e-6, TANH_RANGE) / 128.0;
        let requant_scale = match l.activation {
            _ if last => (max_pre / 127.0).max(1e-8) / (1 << WIDE_BITS) as f32,
            Activation::Tanh => table_step / 256.0,
            Activation::Relu => (max_post / CODE).max(1e-8),
            Activation::Linear => (max_pre / CODE).max(1e-8),
        };
        let out_scale = match l.activation {
            Activation::Tanh if !last => 1.0 / CODE,
            _ => requant_scale,
        };
        let mut weights = Vec::with_capacity(l.weights.len());
        let mut bias = Vec::with_capacity(l.outputs);
        let mut mult = Vec::with_capacity(l.outputs);
        let mut shift = Vec::with_capacity(l.outputs);
        let mut weight_scale = Vec::with_capacity(l.outputs);
        for o in 0..l.outputs {
            let row = &l.weights[o * l.inputs..(o + 1) * l.inputs];
            let max_w = row.iter().fold(0.0f32, |m, w| m.max(w.abs()));
            let sw = if max_w > 0.0 { max_w / 127.0 } else { 1.0 };
            let q: Vec<i8> = row
                .iter()
                .map(|w| (w / sw).round().clamp(-127.0, 127.0) as i8)
                .collect();
            let qb = (f64::from(l.bias[o]) / (f64::from(in_scale) * f64::from(sw))).round();
            bias.push((qb as i64).clamp(-BIAS_LIMIT, BIAS_LIMIT) as i32);
            let (m, s) =
                quantize_multiplier(f64::from(in_scale) * f64::from(sw) / f64::from(requant_scale));
            mult.push(m);
            shift.push(s as u8);
            weights.extend(q.iter().map(|&w| w as u8));
            weight_scale.push(sw);
        }
        let table = match l.activation {
            Activation::Tanh => (-128i32..=128)
                .flat_map(|c| {
                    let t = ((c as f32 * table_step).tanh() * CODE)
                        .round()
                        .clamp(-CODE, CODE);
                    (t as i16).to_le_bytes()
                })
                .collect(),
            _ => Vec::new(),
        };
        layers.push(QuantLayer {
            inputs: l.inputs as u16,
            outputs: l.outputs as u16,
            activation: l.activation,
            weights,
            bias: le32(bias),
            multiplier: le32(mult),
            shift,
            table,
            weight_scale,
            pre_scale: requant_scale,
            table_step,
            out_scale,
        });
        in_scale = out_scale;
    }
    QuantMlp {
        input_scale,
        layers,
    }
}

impl QuantMlp {
    /// The runtime's view of the layers.
    pub fn layers(&self) -> Vec<QLayer<'_>> {
        self.layers
            .iter()
            .map(|l| QLayer {
                inputs: l.inputs,
                outputs: l.outputs,
                activation: l.activation,
                weights: &l.weights,
                bias: &l.bias,
                multiplier: &l.multiplier,
                shift: &l.shift,
                table: &l.table,
            })
            .collect()
    }

    pub fn quantize_input(&self, x: &[f32]) -> Vec<i16> {
        x.iter()
            .map(|v| (v / self.input_scale).round().clamp(-CODE, CODE) as i16)
            .collect()
    }

    /// The quantised forward pass (the runtime's kernel), dequantised.
    pub fn forward(&self, x: &[f32]) -> Vec<f32> {
        let q = self.quantize_input(x);
        let mut scratch = Box::new([[0i16; MAX_WIDTH]; 2]);
        let mut logits = vec![0i32; MAX_WIDTH];
        let layers = self.layers();
        let Ok(out) = forward_logits(&layers, &q, &mut scratch, &mut logits) else {
            return Vec::new();
        };
        let s = self.layers.last().map_or(1.0, |l| l.out_scale);
        out.iter().map(|&c| s * c as f32).collect()
    }

    /// Per output, a bound on `|quantised output − float output|` at input `x`,
    /// from the quantisation steps: each layer adds the propagated input
    /// error `Σ |ŵ| e_in`, the weight rounding `s_w/2 · Σ |x|`, the bias
    /// rounding (at most `s_x s_w / 2`), the requantisation rounding (two roundings, at
    /// most one output step), and
    /// what clamping to the codes cuts off; tanh and ReLU are 1-Lipschitz,
    /// and the tanh table adds its own rounding (half a code, twice).
    pub fn error_bound(&self, net: &FloatMlp, x: &[f32]) -> Vec<f32> {
        let trace = net.trace(x);
        let mut e_in: Vec<f32> = vec![self.input_scale / 2.0; x.len()];
        let mut x_abs: Vec<f32> = x.iter().map(|v| v.abs() + self.input_scale / 2.0).collect();
        let mut in_scale = self.input_scale;
        for (k, (l, fl)) in self.layers.iter().zip(&net.layers).enumerate() {
            let (pre, post) = &trace[k];
            let n_in = usize::from(l.inputs);
            let mut e_out = Vec::with_capacity(usize::from(l.outputs));
            for (o, &pre_o) in pre.iter().enumerate().take(usize::from(l.outputs)) {
                let sw = l.weight_scale[o];
                let row = &l.weights[o * n_in..(o + 1) * n_in];
                let propagated: f32 = row
                    .iter()
                    .zip(&e_in)
                    .map(|(&w, e)| (w as i8 as f32 * sw).abs() * e)
                    .sum();
                let weight_rounding: f32 = sw / 2.0 * x_abs.iter().sum::<f32>();
                // The stored bias against the float one: its rounding and,
                // for an extreme bias, the clamp to ±2³⁰.
                let code = l
                    .bias
                    .chunks_exact(4)
                    .nth(o)
                    .map_or(0, |c| i32::from_le_bytes([c[0], c[1], c[2], c[3]]));
                let bias_rounding = (f64::from(fl.bias[o])
                    - f64::from(code) * f64::from(in_scale) * f64::from(sw))
                .abs() as f32
                    * (1.0 + 1e-5);
                // Two roundings (high multiply, right shift): at most one step.
                let requant = l.pre_scale * (1.0 + 1e-5);
                let last = k + 1 == self.layers.len();
                let range = match fl.activation {
                    _ if last => f32::INFINITY,
                    Activation::Tanh => l.table_step * 128.0,
                    _ => l.pre_scale * (CODE + 0.5),
                };
                let e_pre = propagated + weight_rounding + bias_rounding + requant;
                let e = match fl.activation {
                    Activation::Tanh => {
                        // Entries are rounded (half a code each), so is
                        // the interpolated result; chords of tanh stay
                        // within step²/8 · max|tanh''| (< 0.77) of it.
                        let cut = (pre_o.abs().tanh() - range.tanh()).max(0.0);
                        let chord = l.table_step * l.table_step / 8.0 * 0.77;
                        e_pre + 1.0 / CODE + chord + cut
                    }
                    Activation::Relu => e_pre + (pre_o - l.pre_scale * (CODE + 0.5)).max(0.0),
                    Activation::Linear => e_pre + (pre_o.abs() - range).max(0.0),
                };
                e_out.push(e + 1e-6);
            }
            x_abs = post.iter().zip(&e_out).map(|(p, e)| p.abs() + e).collect();
            e_in = e_out;
            in_scale = l.out_scale;
        }
        e_in
    }

    /// Bytes of the quantised tables.
    pub fn table_bytes(&self) -> usize {
        self.layers
            .iter()
            .map(|l| {
                l.weights.len() + l.bias.len() + l.multiplier.len() + l.shift.len() + l.table.len()
            })
            .sum()
    }
}
