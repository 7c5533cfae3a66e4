//! int8 multilayer perceptrons, integer-only (the TFLite quantisation
//! scheme): int8 activations `real = scale · (q − zero)`, per-output-channel
//! symmetric int8 weights, int32 biases (the input zero point folded in by
//! the compiler), requantisation by an int32 multiplier and a shift
//! (gemmlowp's rounding doubling high multiply and rounding right shift),
//! tanh through a 256-entry int8 table, or ReLU as a clamp at the zero
//! point. Layers borrow their tables from the blob (any alignment).
//!
//! Hand-written because the arithmetic must match the compiler's quantiser
//! bit for bit on host and MCU, with no allocation and no panics; no crate
//! offers that for `no_std` on Cortex-M.

use crate::le;

/// A layer's activation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Activation {
    /// The requantised pre-activation, as is.
    Linear,
    /// `max(q, zero)`.
    Relu,
    /// The 256-entry table at the requantised pre-activation, which has 8
    /// extra fraction bits: linear interpolation between adjacent entries.
    Tanh,
}

/// One quantised layer over borrowed little-endian tables.
#[derive(Clone, Copy, Debug)]
pub struct QLayer<'a> {
    pub inputs: u16,
    pub outputs: u16,
    pub activation: Activation,
    /// `outputs × inputs` int8 weights, row-major (as bytes).
    pub weights: &'a [u8],
    /// `outputs` int32 biases with `−zero_in · Σ w` folded in.
    pub bias: &'a [u8],
    /// `outputs` int32 requantisation multipliers (Q31, in [2³⁰, 2³¹)).
    pub multiplier: &'a [u8],
    /// `outputs` int8 shifts: the multiplier is `m · 2^(shift − 31)`.
    pub shift: &'a [u8],
    /// Zero point of the requantised output.
    pub out_zero: i8,
    /// 256 int8 entries (tanh layers).
    pub table: &'a [u8],
}

/// Why a forward pass was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MlpError {
    /// Layer `.0`'s tables have the wrong sizes or do not chain.
    Shape(usize),
    /// A layer is wider than the scratch buffers.
    TooWide(usize),
}

/// gemmlowp's `SaturatingRoundingDoublingHighMul`.
pub fn rounding_doubling_high_mul(a: i32, b: i32) -> i32 {
    if a == i32::MIN && b == i32::MIN {
        return i32::MAX;
    }
    let ab = i64::from(a).wrapping_mul(i64::from(b));
    let nudge: i64 = if ab >= 0 { 1 << 30 } else { 1 - (1 << 30) };
    let q = ab.wrapping_add(nudge) / (1i64 << 31);
    i32::try_from(q).unwrap_or(if q > 0 { i32::MAX } else { i32::MIN })
}

/// gemmlowp's `RoundingDivideByPOT` (round half away from zero), in 32-bit
/// arithmetic (the M4 has no 64-bit ALU): the remainder `x & mask` is
/// non-negative, so comparing it unsigned is gemmlowp's signed compare.
pub fn rounding_divide_by_pot(x: i32, exponent: u32) -> i32 {
    if exponent == 0 {
        return x;
    }
    let e = exponent.min(31);
    let mask = (1u32 << e).wrapping_sub(1);
    let remainder = (x as u32) & mask;
    let threshold = (mask >> 1).wrapping_add(u32::from(x < 0));
    (x >> e).wrapping_add(i32::from(remainder > threshold))
}

/// `acc · multiplier · 2^(shift − 31)`, rounded, as TFLite's
/// `MultiplyByQuantizedMultiplier`.
pub fn requantize(acc: i32, multiplier: i32, shift: i8) -> i32 {
    let left = u32::try_from(shift.max(0)).unwrap_or(0).min(30);
    let right = u32::from(shift.min(0).unsigned_abs());
    let scaled = acc.saturating_mul(1i32 << left);
    rounding_divide_by_pot(rounding_doubling_high_mul(scaled, multiplier), right)
}

impl QLayer<'_> {
    /// Checks the tables' sizes.
    pub fn check(&self, index: usize) -> Result<(), MlpError> {
        let (i, o) = (usize::from(self.inputs), usize::from(self.outputs));
        let sizes_ok = self.weights.len() == i.saturating_mul(o)
            && self.bias.len() == o.saturating_mul(4)
            && self.multiplier.len() == o.saturating_mul(4)
            && self.shift.len() == o
            && (self.activation != Activation::Tanh || self.table.len() == 256);
        if sizes_ok && i > 0 && o > 0 {
            Ok(())
        } else {
            Err(MlpError::Shape(index))
        }
    }

    /// One layer: `out[o] = act(zero + requant(bias[o] + Σ w[o,i] · x[i]))`.
    pub fn forward(&self, x: &[i8], out: &mut [i8]) -> Result<(), MlpError> {
        let (n_in, n_out) = (usize::from(self.inputs), usize::from(self.outputs));
        let (Some(x), Some(out)) = (x.get(..n_in), out.get_mut(..n_out)) else {
            return Err(MlpError::Shape(0));
        };
        if self.weights.len() != n_in.saturating_mul(n_out) || n_in == 0 {
            return Err(MlpError::Shape(0));
        }
        let zero = i32::from(self.out_zero);
        let prep = Prepared::new(x);
        let params = self
            .bias
            .chunks_exact(4)
            .zip(self.multiplier.chunks_exact(4))
            .zip(self.shift.iter());
        let layer = Rows {
            weights: self.weights,
            n: n_in,
            x,
            prep: &prep,
        };
        // One loop per activation, so the per-output work inlines.
        match self.activation {
            Activation::Linear => layer.finish(params, out, zero, |q| q.clamp(-128, 127) as i8),
            Activation::Relu => layer.finish(params, out, zero, |q| q.clamp(zero, 127) as i8),
            Activation::Tanh => {
                let table: &[u8; 256] = self.table.try_into().map_err(|_| MlpError::Shape(0))?;
                layer.finish(params, out, zero, |q| interpolate(table, q))
            }
        }
        Ok(())
    }
}

/// A layer's weights against one input, for [`Rows::finish`].
struct Rows<'a> {
    weights: &'a [u8],
    n: usize,
    x: &'a [i8],
    prep: &'a Prepared,
}

impl Rows<'_> {
    /// `out[o] = act(zero + requant(Σ w[o,i] x[i] + bias[o]))`, two rows
    /// at a time.
    #[inline(always)]
    fn finish<'p>(
        &self,
        mut params: impl Iterator<Item = ((&'p [u8], &'p [u8]), &'p u8)>,
        out: &mut [i8],
        zero: i32,
        act: impl Fn(i32) -> i8,
    ) {
        let mut one = |acc: i32, y: &mut i8| {
            if let Some(((b, m), &shift)) = params.next() {
                let q = requantize(acc.wrapping_add(le4(b)), le4(m), shift as i8);
                *y = act(q.saturating_add(zero));
            }
        };
        let n = self.n;
        let mut outs = out.chunks_exact_mut(2);
        let mut pairs = self.weights.chunks_exact(n.saturating_mul(2).max(1));
        for (pair, ys) in (&mut pairs).zip(&mut outs) {
            let (w0, w1) = pair.split_at(n);
            let (a, b) = dot2(w0, w1, self.x, self.prep);
            if let [y0, y1] = ys {
                one(a, y0);
                one(b, y1);
            }
        }
        if let (Some(y), Some(row)) = (
            outs.into_remainder().first_mut(),
            pairs.remainder().get(..n),
        ) {
            one(dot(row, self.x), y);
        }
    }
}

/// A little-endian int32 from a 4-byte chunk.
#[inline(always)]
fn le4(b: &[u8]) -> i32 {
    <[u8; 4]>::try_from(b).map_or(0, i32::from_le_bytes)
}

/// The tanh table at a code with 8 fraction bits (`q = 256 · code + frac`),
/// linearly interpolated.
#[inline(always)]
fn interpolate(table: &[u8; 256], q: i32) -> i8 {
    let q = q.clamp(-128 * 256, 127 * 256);
    // In 0..=255 after the clamp.
    let idx = (q >> 8).wrapping_add(128) as u8;
    let frac = q & 0xFF;
    let at = |i: u8| table.get(usize::from(i)).map_or(0, |&t| i32::from(t as i8));
    let (lo, hi) = (at(idx), at(idx.saturating_add(1)));
    let mixed = lo
        .wrapping_mul(256i32.wrapping_sub(frac))
        .wrapping_add(hi.wrapping_mul(frac))
        .wrapping_add(128);
    (mixed >> 8).clamp(-128, 127) as i8
}

impl QLayer<'_> {
    /// A linear layer with int32 outputs (no int8 clamp): the compiler
    /// scales its multipliers for an output step 2¹⁶ times finer, which
    /// keeps logits and Values free of the last rounding.
    pub fn forward_wide(&self, x: &[i8], out: &mut [i32]) -> Result<(), MlpError> {
        let (n_in, n_out) = (usize::from(self.inputs), usize::from(self.outputs));
        let (Some(x), Some(out)) = (x.get(..n_in), out.get_mut(..n_out)) else {
            return Err(MlpError::Shape(0));
        };
        if self.weights.len() != n_in.saturating_mul(n_out) || n_in == 0 {
            return Err(MlpError::Shape(0));
        }
        let prep = Prepared::new(x);
        let zero = i32::from(self.out_zero);
        let mut emit = |o: usize, d: i32| {
            let acc = d.wrapping_add(le::i32_item(self.bias, o).unwrap_or(0));
            let m = le::i32_item(self.multiplier, o).unwrap_or(0);
            let shift = self.shift.get(o).map_or(0, |&s| s as i8);
            if let Some(y) = out.get_mut(o) {
                *y = requantize(acc, m, shift).saturating_add(zero);
            }
        };
        rows_dot(self.weights, n_in, n_out, x, &prep, &mut emit);
        Ok(())
    }
}

/// `Σ w[i] · x[i]` over int8, accumulated in int32 (portable kernel).
/// Sixteen independent lanes let the compiler vectorise it (x86-64's
/// baseline SSE2 multiply-adds int16 pairs into int32: `pmaddwd`); the sum
/// is exact, so the lane order does not change the result.
#[cfg(not(all(target_arch = "arm", feature = "dsp")))]
fn dot(w: &[u8], x: &[i8]) -> i32 {
    const LANES: usize = 16;
    let mut lanes = [0i32; LANES];
    let (wc, xc) = (w.chunks_exact(LANES), x.chunks_exact(LANES));
    let (wr, xr) = (wc.remainder(), xc.remainder());
    for (wq, xq) in wc.zip(xc) {
        for ((l, &wv), &xv) in lanes.iter_mut().zip(wq).zip(xq) {
            *l = l.wrapping_add(i32::from(i16::from(wv as i8).wrapping_mul(i16::from(xv))));
        }
    }
    let tail = wr.iter().zip(xr).fold(0i32, |acc, (&w, &x)| {
        acc.wrapping_add(i32::from(w as i8).wrapping_mul(i32::from(x)))
    });
    lanes.iter().fold(tail, |acc, &l| acc.wrapping_add(l))
}

/// `Σ w[i] · x[i]` with the Cortex-M4 DSP extension: two int8 pairs
/// sign-extended to int16 lanes (SXTB16) and multiply-accumulated per
/// instruction (SMLAD); cargo feature `dsp` on ARM. Same result as the
/// portable kernel (checked under QEMU by the firmware tests): int32
/// wrapping accumulation of exact products.
#[cfg(all(target_arch = "arm", feature = "dsp"))]
fn dot(w: &[u8], x: &[i8]) -> i32 {
    let mut acc: i32 = 0;
    let mut wc = w.chunks_exact(8);
    let mut xc = x.chunks_exact(8);
    for (wq, xq) in (&mut wc).zip(&mut xc) {
        let (Some(w0), Some(w1), Some(x0), Some(x1)) = (
            wq.first_chunk::<4>(),
            wq.last_chunk::<4>(),
            xq.first_chunk::<4>(),
            xq.last_chunk::<4>(),
        ) else {
            break;
        };
        let (w0, w1) = (u32::from_le_bytes(*w0), u32::from_le_bytes(*w1));
        let (x0, x1) = (
            u32::from_le_bytes(x0.map(|v| v as u8)),
            u32::from_le_bytes(x1.map(|v| v as u8)),
        );
        // SAFETY: pure register arithmetic, no memory access.
        unsafe {
            core::arch::asm!(
                "sxtb16 {we}, {w0}",
                "sxtb16 {xe}, {x0}",
                "smlad {acc}, {we}, {xe}, {acc}",
                "sxtb16 {we}, {w0}, ror #8",
                "sxtb16 {xe}, {x0}, ror #8",
                "smlad {acc}, {we}, {xe}, {acc}",
                "sxtb16 {we}, {w1}",
                "sxtb16 {xe}, {x1}",
                "smlad {acc}, {we}, {xe}, {acc}",
                "sxtb16 {we}, {w1}, ror #8",
                "sxtb16 {xe}, {x1}, ror #8",
                "smlad {acc}, {we}, {xe}, {acc}",
                w0 = in(reg) w0,
                w1 = in(reg) w1,
                x0 = in(reg) x0,
                x1 = in(reg) x1,
                we = out(reg) _,
                xe = out(reg) _,
                acc = inout(reg) acc,
                options(pure, nomem, nostack),
            );
        }
    }
    for (&w, &x) in wc.remainder().iter().zip(xc.remainder()) {
        acc = acc.wrapping_add(i32::from(w as i8).wrapping_mul(i32::from(x)));
    }
    acc
}

/// `emit(o, Σ_i w[o, i] · x[i])` for every row `o` of a row-major
/// `rows × n` weight table, two rows at a time (they share the input's
/// loads and, with the DSP kernel, its widening).
fn rows_dot(
    weights: &[u8],
    n: usize,
    rows: usize,
    x: &[i8],
    prep: &Prepared,
    emit: &mut impl FnMut(usize, i32),
) {
    let mut pairs = weights.chunks_exact(n.saturating_mul(2).max(1));
    let mut o = 0usize;
    for pair in &mut pairs {
        if o.saturating_add(1) >= rows {
            break;
        }
        let (w0, w1) = pair.split_at(n);
        let (a, b) = dot2(w0, w1, x, prep);
        emit(o, a);
        emit(o.saturating_add(1), b);
        o = o.saturating_add(2);
    }
    if o < rows {
        if let Some(row) = o
            .checked_mul(n)
            .and_then(|s| weights.get(s..s.checked_add(n)?))
        {
            emit(o, dot(row, x));
        }
    }
}

/// What a layer precomputes from its input for the dot products: nothing
/// for the portable kernel.
#[cfg(not(any(all(target_arch = "arm", feature = "dsp"), target_arch = "x86_64")))]
struct Prepared;

#[cfg(not(any(all(target_arch = "arm", feature = "dsp"), target_arch = "x86_64")))]
impl Prepared {
    fn new(_: &[i8]) -> Self {
        Prepared
    }
}

#[cfg(not(any(all(target_arch = "arm", feature = "dsp"), target_arch = "x86_64")))]
fn dot2(w0: &[u8], w1: &[u8], x: &[i8], _: &Prepared) -> (i32, i32) {
    (dot(w0, x), dot(w1, x))
}

/// The host kernel (x86-64, whose baseline SSE2 every such CPU has): the
/// input widened to int16 once per layer, then per 16 inputs and row one
/// load, two unpack-and-shift sign extensions and two PMADDWD (int16
/// pairs multiplied and summed into int32, exact: |w·x| ≤ 2¹⁴).
#[cfg(target_arch = "x86_64")]
struct Prepared {
    wide: [i16; WIDE_INPUTS_X86],
    blocks: usize,
}

#[cfg(target_arch = "x86_64")]
const WIDE_INPUTS_X86: usize = 256;

#[cfg(target_arch = "x86_64")]
impl Prepared {
    fn new(x: &[i8]) -> Self {
        let mut p = Prepared {
            wide: [0; WIDE_INPUTS_X86],
            blocks: 0,
        };
        for (w, &v) in p.wide.iter_mut().zip(x) {
            *w = i16::from(v);
        }
        p.blocks = x.len().min(WIDE_INPUTS_X86) / 16;
        p
    }
}

#[cfg(target_arch = "x86_64")]
fn dot2(w0: &[u8], w1: &[u8], x: &[i8], prep: &Prepared) -> (i32, i32) {
    use core::arch::x86_64::{
        __m128i, _mm_add_epi32, _mm_cvtsi128_si32, _mm_loadu_si128, _mm_madd_epi16,
        _mm_setzero_si128, _mm_shuffle_epi32, _mm_srai_epi16, _mm_unpackhi_epi8, _mm_unpacklo_epi8,
    };
    let blocks = prep.blocks.min(w0.len() / 16).min(w1.len() / 16);
    // SAFETY: SSE2 is part of x86-64; every load reads 16 bytes inside
    // `w0`, `w1` (at least 16·blocks long) or `prep.wide` (16 int16 per
    // block, blocks ≤ 256 / 16).
    let (a0, a1) = unsafe {
        let sum = |v: __m128i| {
            let v = _mm_add_epi32(v, _mm_shuffle_epi32(v, 0b01_00_11_10));
            let v = _mm_add_epi32(v, _mm_shuffle_epi32(v, 0b10_11_00_01));
            _mm_cvtsi128_si32(v)
        };
        let (mut acc0, mut acc1) = (_mm_setzero_si128(), _mm_setzero_si128());
        for ((c0, c1), xs) in w0
            .chunks_exact(16)
            .zip(w1.chunks_exact(16))
            .zip(prep.wide.chunks_exact(16))
            .take(blocks)
        {
            let xl = _mm_loadu_si128(xs.as_ptr().cast());
            let xh = _mm_loadu_si128(xs.as_ptr().wrapping_add(8).cast());
            let v0 = _mm_loadu_si128(c0.as_ptr().cast());
            let v1 = _mm_loadu_si128(c1.as_ptr().cast());
            let (l0, h0) = (
                _mm_srai_epi16(_mm_unpacklo_epi8(v0, v0), 8),
                _mm_srai_epi16(_mm_unpackhi_epi8(v0, v0), 8),
            );
            let (l1, h1) = (
                _mm_srai_epi16(_mm_unpacklo_epi8(v1, v1), 8),
                _mm_srai_epi16(_mm_unpackhi_epi8(v1, v1), 8),
            );
            acc0 = _mm_add_epi32(
                acc0,
                _mm_add_epi32(_mm_madd_epi16(l0, xl), _mm_madd_epi16(h0, xh)),
            );
            acc1 = _mm_add_epi32(
                acc1,
                _mm_add_epi32(_mm_madd_epi16(l1, xl), _mm_madd_epi16(h1, xh)),
            );
        }
        (sum(acc0), sum(acc1))
    };
    let done = blocks.saturating_mul(16);
    let tail = |w: &[u8], acc: i32| {
        w.iter().zip(x).skip(done).fold(acc, |a, (&w, &x)| {
            a.wrapping_add(i32::from(w as i8).wrapping_mul(i32::from(x)))
        })
    };
    (tail(w0, a0), tail(w1, a1))
}

/// Widest input the DSP kernel widens in one go.
#[cfg(all(target_arch = "arm", feature = "dsp"))]
const WIDE_INPUTS: usize = 256;

/// The input widened once per layer into SMLAD's int16 pairs: for inputs
/// `4k..4k+4`, word `2k` holds `(x₀, x₂)` and word `2k+1` `(x₁, x₃)` —
/// the order SXTB16 and SXTB16-ROR-8 give the weights.
#[cfg(all(target_arch = "arm", feature = "dsp"))]
struct Prepared {
    words: [u32; WIDE_INPUTS / 2],
    quads: usize,
}

#[cfg(all(target_arch = "arm", feature = "dsp"))]
impl Prepared {
    fn new(x: &[i8]) -> Self {
        let mut p = Prepared {
            words: [0; WIDE_INPUTS / 2],
            quads: 0,
        };
        for (pair, q) in p.words.chunks_exact_mut(2).zip(x.chunks_exact(4)) {
            let Some(q) = q.first_chunk::<4>() else {
                break;
            };
            let v = u32::from_le_bytes(q.map(|b| b as u8));
            let (even, odd): (u32, u32);
            // SAFETY: register arithmetic only.
            unsafe {
                core::arch::asm!(
                    "sxtb16 {e}, {v}",
                    "sxtb16 {o}, {v}, ror #8",
                    v = in(reg) v,
                    e = out(reg) even,
                    o = out(reg) odd,
                    options(pure, nomem, nostack),
                );
            }
            if let [a, b] = pair {
                *a = even;
                *b = odd;
            }
            p.quads = p.quads.saturating_add(1);
        }
        p
    }
}

/// Two rows against the widened input: per 4 inputs one LDRD of the
/// widened pairs, one LDR per row, two SXTB16 and two SMLAD per row.
#[cfg(all(target_arch = "arm", feature = "dsp"))]
fn dot2(w0: &[u8], w1: &[u8], x: &[i8], prep: &Prepared) -> (i32, i32) {
    let quads = prep
        .quads
        .min(w0.len() / 4)
        .min(w1.len() / 4)
        .min(prep.words.len() / 2);
    let (mut a0, mut a1) = (0i32, 0i32);
    if quads > 0 {
        // SAFETY: the loop reads `quads` words from each row (both are at
        // least `4·quads` bytes long; unaligned LDR is allowed on the M4)
        // and `2·quads` words from the word-aligned widened input; it
        // writes only its register operands.
        unsafe {
            core::arch::asm!(
                "2:",
                "ldrd {xe}, {xo}, [{xp}], #8",
                "ldr {w}, [{p0}], #4",
                "sxtb16 {t}, {w}",
                "smlad {a0}, {t}, {xe}, {a0}",
                "sxtb16 {t}, {w}, ror #8",
                "smlad {a0}, {t}, {xo}, {a0}",
                "ldr {w}, [{p1}], #4",
                "sxtb16 {t}, {w}",
                "smlad {a1}, {t}, {xe}, {a1}",
                "sxtb16 {t}, {w}, ror #8",
                "smlad {a1}, {t}, {xo}, {a1}",
                "subs {n}, {n}, #1",
                "bne 2b",
                xp = inout(reg) prep.words.as_ptr() => _,
                p0 = inout(reg) w0.as_ptr() => _,
                p1 = inout(reg) w1.as_ptr() => _,
                n = inout(reg) quads => _,
                xe = out(reg) _,
                xo = out(reg) _,
                w = out(reg) _,
                t = out(reg) _,
                a0 = inout(reg) a0,
                a1 = inout(reg) a1,
                options(nostack, readonly),
            );
        }
    }
    let done = quads.saturating_mul(4);
    let tail = |w: &[u8], acc: i32| {
        w.iter().zip(x).skip(done).fold(acc, |a, (&w, &x)| {
            a.wrapping_add(i32::from(w as i8).wrapping_mul(i32::from(x)))
        })
    };
    (tail(w0, a0), tail(w1, a1))
}

/// Runs the layers in turn on `input`, ping-ponging between two scratch
/// buffers of `N` codes; returns the last layer's output.
pub fn forward<'s, const N: usize>(
    layers: &[QLayer],
    input: &[i8],
    scratch: &'s mut [[i8; N]; 2],
) -> Result<&'s [i8], MlpError> {
    let [a, b] = scratch;
    let first = a.get_mut(..input.len()).ok_or(MlpError::TooWide(0))?;
    first.copy_from_slice(input);
    let mut in_a = true;
    let mut width = input.len();
    for (k, layer) in layers.iter().enumerate() {
        layer.check(k)?;
        if usize::from(layer.inputs) != width {
            return Err(MlpError::Shape(k));
        }
        if usize::from(layer.outputs) > N {
            return Err(MlpError::TooWide(k));
        }
        if in_a {
            layer.forward(&a[..], &mut b[..])?;
        } else {
            layer.forward(&b[..], &mut a[..])?;
        }
        in_a = !in_a;
        width = usize::from(layer.outputs);
    }
    let out = if in_a { &a[..] } else { &b[..] };
    out.get(..width).ok_or(MlpError::TooWide(layers.len()))
}

/// Runs the hidden layers in int8 and the last (linear) layer wide, writing
/// its int32 outputs to `logits`.
pub fn forward_logits<'o, const N: usize>(
    layers: &[QLayer],
    input: &[i8],
    scratch: &mut [[i8; N]; 2],
    logits: &'o mut [i32],
) -> Result<&'o [i32], MlpError> {
    let (last, hidden) = layers.split_last().ok_or(MlpError::Shape(0))?;
    last.check(hidden.len())?;
    if last.activation != Activation::Linear {
        return Err(MlpError::Shape(hidden.len()));
    }
    let h = forward(hidden, input, scratch)?;
    if h.len() != usize::from(last.inputs) {
        return Err(MlpError::Shape(hidden.len()));
    }
    last.forward_wide(h, logits)?;
    logits
        .get(..usize::from(last.outputs))
        .ok_or(MlpError::TooWide(hidden.len()))
}
