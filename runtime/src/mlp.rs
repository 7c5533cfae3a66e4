//! Quantised multilayer perceptrons, integer-only: int8 weights and int16
//! activations (TFLite's "16x8" scheme). Activations are symmetric int16
//! codes `real = scale · q` (zero point 0), weights per-output-channel
//! symmetric int8, biases int32, requantisation by an int32 multiplier and
//! a shift (gemmlowp's rounding doubling high multiply and rounding right
//! shift), tanh through a 257-entry int16 table with linear interpolation,
//! ReLU as a clamp at 0. Layers borrow their tables from the blob (any
//! alignment).
//!
//! Why int16 activations and not int8: on random networks up to
//! 64→256→256→18 the float network with only its hidden activations
//! rounded to int8 steps already picks another action on 0.75 % of inputs,
//! and with weights, activations and inputs rounded 1.02 % — the int8
//! format itself misses the 99 % argmax agreement the runtime issue asks
//! for, however well the kernel rounds (compiler/tests/int8.rs prints these
//! numbers). int16 codes cost no instruction in the DSP kernel (SMLAD takes
//! int16 pairs; int8 inputs had to be widened to them anyway) and 2 bytes
//! instead of 1 per activation of RAM; weights, which make the blob, stay
//! int8. Products `|w·x| ≤ 127 · 32767` summed over ≤ 256 inputs stay
//! below 2³⁰, so int32 accumulation is exact.
//!
//! Hand-written because the arithmetic must match the compiler's quantiser
//! bit for bit on host and MCU, with no allocation and no panics; no crate
//! offers that for `no_std` on Cortex-M.

use crate::le;

/// Largest activation code (codes are symmetric: `−CODE_MAX..=CODE_MAX`).
pub const CODE_MAX: i32 = 32767;
/// Entries of a tanh table: pre-activation codes −128..=128 of its step.
pub const TANH_ENTRIES: usize = 257;
/// Bytes of a layer's header in the blob: inputs u16, outputs u16,
/// activation u8.
pub const LAYER_HEADER: usize = 5;

/// A layer's activation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Activation {
    /// The requantised pre-activation, as is.
    Linear,
    /// `max(q, 0)`.
    Relu,
    /// The 257-entry table at the requantised pre-activation, which has 8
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
    /// `outputs` int32 biases.
    pub bias: &'a [u8],
    /// `outputs` int32 requantisation multipliers (Q31, in [2³⁰, 2³¹)).
    pub multiplier: &'a [u8],
    /// `outputs` int8 shifts: the multiplier is `m · 2^(shift − 31)`.
    pub shift: &'a [u8],
    /// 257 int16 entries (tanh layers), little-endian.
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
///
/// ```
/// use dvg_runtime::mlp::requantize;
/// // A multiplier of 2³⁰ is 0.5: 1000 · 0.5 · 2⁻² = 125.
/// assert_eq!(requantize(1000, 1 << 30, -2), 125);
/// // 10 · 0.5 · 2⁻¹ = 2.5 rounds half away from zero.
/// assert_eq!(requantize(10, 1 << 30, -1), 3);
/// assert_eq!(requantize(-10, 1 << 30, -1), -3);
/// ```
pub fn requantize(acc: i32, multiplier: i32, shift: i8) -> i32 {
    let left = u32::try_from(shift.max(0)).unwrap_or(0).min(30);
    let right = u32::from(shift.min(0).unsigned_abs());
    let scaled = acc.saturating_mul(1i32 << left);
    rounding_divide_by_pot(rounding_doubling_high_mul(scaled, multiplier), right)
}

impl Activation {
    /// The activation's byte in a layer header.
    pub const fn code(self) -> u8 {
        match self {
            Activation::Linear => 0,
            Activation::Relu => 1,
            Activation::Tanh => 2,
        }
    }

    pub const fn from_code(code: u8) -> Option<Self> {
        match code {
            0 => Some(Activation::Linear),
            1 => Some(Activation::Relu),
            2 => Some(Activation::Tanh),
            _ => None,
        }
    }
}

/// Takes the first `n` bytes off `b`.
fn take<'a>(b: &mut &'a [u8], n: usize) -> Option<&'a [u8]> {
    let (head, tail) = (b.get(..n)?, b.get(n..)?);
    *b = tail;
    Some(head)
}

impl<'a> QLayer<'a> {
    /// Writes the layer in the blob's encoding: the header (inputs u16,
    /// outputs u16, activation u8, little-endian), then weights, bias,
    /// multiplier, shift and (tanh) the table. [`QLayer::decode`] reads it.
    pub fn encode(&self, mut write: impl FnMut(&[u8])) {
        let [i0, i1] = self.inputs.to_le_bytes();
        let [o0, o1] = self.outputs.to_le_bytes();
        write(&[i0, i1, o0, o1, self.activation.code()]);
        for table in [
            self.weights,
            self.bias,
            self.multiplier,
            self.shift,
            self.table,
        ] {
            write(table);
        }
    }

    /// Reads one layer off the front of `bytes` (advancing it) and checks
    /// its tables' sizes; `index` names the layer in the error.
    pub fn decode(bytes: &mut &'a [u8], index: usize) -> Result<Self, MlpError> {
        let bad = MlpError::Shape(index);
        let h = take(bytes, LAYER_HEADER).ok_or(bad)?;
        let word = |k: usize| crate::le::u16_le(h, k).ok_or(bad);
        let (inputs, outputs) = (word(0)?, word(2)?);
        let activation = h
            .get(4)
            .copied()
            .and_then(Activation::from_code)
            .ok_or(bad)?;
        let (i, o) = (usize::from(inputs), usize::from(outputs));
        let weights = take(bytes, i.saturating_mul(o)).ok_or(bad)?;
        let bias = take(bytes, o.saturating_mul(4)).ok_or(bad)?;
        let multiplier = take(bytes, o.saturating_mul(4)).ok_or(bad)?;
        let shift = take(bytes, o).ok_or(bad)?;
        let table = match activation {
            Activation::Tanh => take(bytes, 2 * TANH_ENTRIES).ok_or(bad)?,
            _ => &[][..],
        };
        let layer = QLayer {
            inputs,
            outputs,
            activation,
            weights,
            bias,
            multiplier,
            shift,
            table,
        };
        layer.check(index)?;
        Ok(layer)
    }
}

impl QLayer<'_> {
    /// Checks the tables' sizes.
    pub fn check(&self, index: usize) -> Result<(), MlpError> {
        let (i, o) = (usize::from(self.inputs), usize::from(self.outputs));
        let sizes_ok = self.weights.len() == i.saturating_mul(o)
            && self.bias.len() == o.saturating_mul(4)
            && self.multiplier.len() == o.saturating_mul(4)
            && self.shift.len() == o
            && (self.activation != Activation::Tanh || self.table.len() == 2 * TANH_ENTRIES);
        if sizes_ok && i > 0 && o > 0 {
            Ok(())
        } else {
            Err(MlpError::Shape(index))
        }
    }

    /// The layer's input and output slices of `x` and `out`, checked
    /// against its shape.
    #[inline(always)]
    fn operands<'x, 'o, T>(
        &self,
        x: &'x [i16],
        out: &'o mut [T],
    ) -> Result<(&'x [i16], &'o mut [T]), MlpError> {
        let (n_in, n_out) = (usize::from(self.inputs), usize::from(self.outputs));
        let (Some(x), Some(out)) = (x.get(..n_in), out.get_mut(..n_out)) else {
            return Err(MlpError::Shape(0));
        };
        if self.weights.len() != n_in.saturating_mul(n_out) || n_in == 0 {
            return Err(MlpError::Shape(0));
        }
        Ok((x, out))
    }

    /// One layer: `out[o] = act(requant(bias[o] + Σ w[o,i] · x[i]))`.
    pub fn forward(&self, x: &[i16], out: &mut [i16]) -> Result<(), MlpError> {
        let (x, out) = self.operands(x, out)?;
        let n_in = x.len();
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
            Activation::Linear => {
                layer.finish(params, out, |q| q.clamp(-CODE_MAX, CODE_MAX) as i16)
            }
            Activation::Relu => layer.finish(params, out, |q| q.clamp(0, CODE_MAX) as i16),
            Activation::Tanh => {
                let table: &[u8; 2 * TANH_ENTRIES] =
                    self.table.try_into().map_err(|_| MlpError::Shape(0))?;
                layer.finish(params, out, |q| interpolate(table, q))
            }
        }
        Ok(())
    }
}

/// A layer's weights against one input, for [`Rows::finish`].
struct Rows<'a> {
    weights: &'a [u8],
    n: usize,
    x: &'a [i16],
    prep: &'a Prepared,
}

impl Rows<'_> {
    /// `out[o] = act(requant(Σ w[o,i] x[i] + bias[o]))`, two rows at a time.
    #[inline(always)]
    fn finish<'p>(
        &self,
        mut params: impl Iterator<Item = ((&'p [u8], &'p [u8]), &'p u8)>,
        out: &mut [i16],
        act: impl Fn(i32) -> i16,
    ) {
        let mut one = |acc: i32, y: &mut i16| {
            if let Some(((b, m), &shift)) = params.next() {
                *y = act(requantize(acc.wrapping_add(le4(b)), le4(m), shift as i8));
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

/// The tanh table at a code with 8 fraction bits (`q = 256 · code + frac`,
/// code in −128..=128), linearly interpolated.
#[inline(always)]
fn interpolate(table: &[u8; 2 * TANH_ENTRIES], q: i32) -> i16 {
    let q = q.clamp(-128 * 256, 128 * 256);
    // In 0..=256 after the clamp.
    let idx = usize::from((q >> 8).wrapping_add(128) as u16);
    let frac = q & 0xFF;
    let at = |i: usize| {
        let k = i.saturating_mul(2);
        match (table.get(k), table.get(k.saturating_add(1))) {
            (Some(&lo), Some(&hi)) => Some(i32::from(i16::from_le_bytes([lo, hi]))),
            _ => None,
        }
    };
    let lo = at(idx).unwrap_or(0);
    let hi = at(idx.saturating_add(1)).unwrap_or(lo);
    let mixed = lo
        .wrapping_mul(256i32.wrapping_sub(frac))
        .wrapping_add(hi.wrapping_mul(frac))
        .wrapping_add(128);
    (mixed >> 8).clamp(-CODE_MAX, CODE_MAX) as i16
}

impl QLayer<'_> {
    /// A linear layer with int32 outputs (no int16 clamp): the compiler
    /// scales its multipliers for an output step 2¹⁶ times finer than its
    /// calibrated int8-sized step, which keeps logits and Values free of
    /// the last rounding.
    pub fn forward_wide(&self, x: &[i16], out: &mut [i32]) -> Result<(), MlpError> {
        let (x, out) = self.operands(x, out)?;
        let (n_in, n_out) = (x.len(), out.len());
        let prep = Prepared::new(x);
        let mut emit = |o: usize, d: i32| {
            let acc = d.wrapping_add(le::i32_item(self.bias, o).unwrap_or(0));
            let m = le::i32_item(self.multiplier, o).unwrap_or(0);
            let shift = self.shift.get(o).map_or(0, |&s| s as i8);
            if let Some(y) = out.get_mut(o) {
                *y = requantize(acc, m, shift);
            }
        };
        rows_dot(self.weights, n_in, n_out, x, &prep, &mut emit);
        Ok(())
    }
}

/// `Σ w[i] · x[i]`, int8 weights by int16 codes, accumulated in int32
/// (exact: see the module doc). Sixteen independent lanes let the
/// compiler vectorise it; the sum is exact, so the lane order does not
/// change the result. The DSP and x86 kernels use it for a layer's odd
/// last row only.
fn dot(w: &[u8], x: &[i16]) -> i32 {
    const LANES: usize = 16;
    let mut lanes = [0i32; LANES];
    let (wc, xc) = (w.chunks_exact(LANES), x.chunks_exact(LANES));
    let (wr, xr) = (wc.remainder(), xc.remainder());
    for (wq, xq) in wc.zip(xc) {
        for ((l, &wv), &xv) in lanes.iter_mut().zip(wq).zip(xq) {
            *l = l.wrapping_add(i32::from(wv as i8).wrapping_mul(i32::from(xv)));
        }
    }
    let tail = wr.iter().zip(xr).fold(0i32, |acc, (&w, &x)| {
        acc.wrapping_add(i32::from(w as i8).wrapping_mul(i32::from(x)))
    });
    lanes.iter().fold(tail, |acc, &l| acc.wrapping_add(l))
}

/// `emit(o, Σ_i w[o, i] · x[i])` for every row `o` of a row-major
/// `rows × n` weight table, two rows at a time (they share the input's
/// loads).
fn rows_dot(
    weights: &[u8],
    n: usize,
    rows: usize,
    x: &[i16],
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
/// for the portable and the x86 kernels (the int16 codes are PMADDWD's
/// operands as they are).
#[cfg(not(all(target_arch = "arm", feature = "dsp")))]
struct Prepared;

#[cfg(not(all(target_arch = "arm", feature = "dsp")))]
impl Prepared {
    fn new(_: &[i16]) -> Self {
        Prepared
    }
}

#[cfg(not(any(all(target_arch = "arm", feature = "dsp"), target_arch = "x86_64")))]
fn dot2(w0: &[u8], w1: &[u8], x: &[i16], _: &Prepared) -> (i32, i32) {
    (dot(w0, x), dot(w1, x))
}

/// The host kernel (x86-64, whose baseline SSE2 every such CPU has): per
/// 16 inputs and row one load of weights, two unpack-and-shift sign
/// extensions to int16 and two PMADDWD (int16 pairs multiplied and summed
/// into int32, exact) against the input codes.
#[cfg(target_arch = "x86_64")]
fn dot2(w0: &[u8], w1: &[u8], x: &[i16], _: &Prepared) -> (i32, i32) {
    use core::arch::x86_64::{
        __m128i, _mm_add_epi32, _mm_cvtsi128_si32, _mm_loadu_si128, _mm_madd_epi16,
        _mm_setzero_si128, _mm_shuffle_epi32, _mm_srai_epi16, _mm_unpackhi_epi8, _mm_unpacklo_epi8,
    };
    let blocks = (x.len() / 16).min(w0.len() / 16).min(w1.len() / 16);
    // SAFETY: SSE2 is part of x86-64; every load reads 16 bytes inside
    // `w0`, `w1` (at least 16·blocks bytes long) or `x` (at least
    // 16·blocks int16 long).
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
            .zip(x.chunks_exact(16))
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

/// Widest input the DSP kernel packs in one go.
#[cfg(all(target_arch = "arm", feature = "dsp"))]
const WIDE_INPUTS: usize = 256;

/// The input codes packed once per layer into SMLAD's int16 pairs: for
/// inputs `4k..4k+4`, word `2k` holds `(x₀, x₂)` and word `2k+1`
/// `(x₁, x₃)` — the order SXTB16 and SXTB16-ROR-8 give the weights.
#[cfg(all(target_arch = "arm", feature = "dsp"))]
struct Prepared {
    words: [u32; WIDE_INPUTS / 2],
    quads: usize,
}

#[cfg(all(target_arch = "arm", feature = "dsp"))]
impl Prepared {
    fn new(x: &[i16]) -> Self {
        let mut p = Prepared {
            words: [0; WIDE_INPUTS / 2],
            quads: 0,
        };
        let half = |v: i16| u32::from(v as u16);
        for (pair, q) in p.words.chunks_exact_mut(2).zip(x.chunks_exact(4)) {
            if let ([a, b], [x0, x1, x2, x3]) = (pair, q) {
                *a = half(*x0) | (half(*x2) << 16);
                *b = half(*x1) | (half(*x3) << 16);
                p.quads = p.quads.saturating_add(1);
            }
        }
        p
    }
}

/// Two rows against the packed input: per 4 inputs one LDRD of the packed
/// pairs, one LDR per row, two SXTB16 and two SMLAD per row.
#[cfg(all(target_arch = "arm", feature = "dsp"))]
fn dot2(w0: &[u8], w1: &[u8], x: &[i16], prep: &Prepared) -> (i32, i32) {
    let quads = prep
        .quads
        .min(w0.len() / 4)
        .min(w1.len() / 4)
        .min(prep.words.len() / 2);
    let (mut a0, mut a1) = (0i32, 0i32);
    if quads > 0 {
        // SAFETY: the loop reads `quads` words from each row (both are at
        // least `4·quads` bytes long; unaligned LDR is allowed on the M4)
        // and `2·quads` words from the word-aligned packed input; it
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
    input: &[i16],
    scratch: &'s mut [[i16; N]; 2],
) -> Result<&'s [i16], MlpError> {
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

/// Runs the hidden layers in int16 codes and the last (linear) layer wide,
/// writing its int32 outputs to `logits`.
pub fn forward_logits<'o, const N: usize>(
    layers: &[QLayer],
    input: &[i16],
    scratch: &mut [[i16; N]; 2],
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

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::indexing_slicing)]
    use super::*;

    /// Little-endian bytes of `i32`s.
    fn words(v: &[i32]) -> [u8; 8] {
        let mut out = [0u8; 8];
        for (o, x) in out.chunks_exact_mut(4).zip(v) {
            o.copy_from_slice(&x.to_le_bytes());
        }
        out
    }

    const HALF: i32 = 1 << 30;

    #[test]
    fn requantize_by_hand() {
        // 0.5 · 2⁰: 26 → 13; 0.5 · 2¹: 26 → 26; 0.5 · 2⁻³: 800 → 50.
        assert_eq!(requantize(26, HALF, 0), 13);
        assert_eq!(requantize(26, HALF, 1), 26);
        assert_eq!(requantize(800, HALF, -3), 50);
        // 7 · 0.5 / 2 = 1.75 → 2; −1.75 → −2.
        assert_eq!(requantize(7, HALF, -1), 2);
        assert_eq!(requantize(-7, HALF, -1), -2);
        // Saturation: the doubling high multiply of i32::MIN by itself.
        assert_eq!(rounding_doubling_high_mul(i32::MIN, i32::MIN), i32::MAX);
    }

    /// A 2 → 2 layer, weights [[1, 2], [3, −1]], bias [10, −1], scale 0.5:
    /// at x = [4, 7], out = [0.5 · (4 + 14 + 10), 0.5 · (12 − 7 − 1)] = [14, 2].
    #[test]
    fn linear_and_relu_layers_by_hand() {
        let weights = [1i8 as u8, 2, 3, (-1i8) as u8];
        let bias = words(&[10, -1]);
        let multiplier = words(&[HALF, HALF]);
        let shift = [0u8, 0];
        let mut layer = QLayer {
            inputs: 2,
            outputs: 2,
            activation: Activation::Linear,
            weights: &weights,
            bias: &bias,
            multiplier: &multiplier,
            shift: &shift,
            table: &[],
        };
        let mut out = [0i16; 2];
        layer.forward(&[4, 7], &mut out).unwrap();
        assert_eq!(out, [14, 2]);
        // x = [−4, −7]: [0.5 · (−4 − 14 + 10), 0.5 · (−12 + 7 − 1)] = [−4, −3];
        // relu clips both to 0.
        layer.forward(&[-4, -7], &mut out).unwrap();
        assert_eq!(out, [-4, -3]);
        layer.activation = Activation::Relu;
        layer.forward(&[-4, -7], &mut out).unwrap();
        assert_eq!(out, [0, 0]);
        let mut wide = [0i32; 2];
        layer.activation = Activation::Linear;
        layer.forward_wide(&[4, 7], &mut wide).unwrap();
        assert_eq!(wide, [14, 2]);
    }

    /// A tanh layer reads its table at the requantised pre-activation,
    /// which has 8 fraction bits: with entry k = 2k, the pre-activation
    /// 1792 · 0.5 = 896 = 256 · 3 + 128 lies halfway between entries
    /// 131 and 132 (code 3), so the output is (262 + 264) / 2 = 263.
    #[test]
    fn tanh_table_interpolates_by_hand() {
        let mut table = [0u8; 2 * TANH_ENTRIES];
        for (k, e) in table.chunks_exact_mut(2).enumerate() {
            e.copy_from_slice(&(2 * k as i16).to_le_bytes());
        }
        let bias = [0u8; 4];
        let multiplier = HALF.to_le_bytes();
        let layer = QLayer {
            inputs: 1,
            outputs: 1,
            activation: Activation::Tanh,
            weights: &[1],
            bias: &bias,
            multiplier: &multiplier,
            shift: &[0],
            table: &table,
        };
        let mut out = [0i16; 1];
        layer.forward(&[1792], &mut out).unwrap();
        assert_eq!(out, [263]);
        // Far past the table's end (32767 · 0.5 · 2² = 65534 > 128 · 256):
        // its last entry, 2 · 256.
        let steep = QLayer {
            shift: &[2],
            ..layer
        };
        steep.forward(&[i16::MAX], &mut out).unwrap();
        assert_eq!(out, [512]);
        steep.forward(&[i16::MIN + 1], &mut out).unwrap();
        assert_eq!(out, [0]);
    }

    /// What `encode` writes, `decode` reads back; truncated input, an
    /// unknown activation and mismatched tables are refused.
    #[test]
    fn layer_encoding_round_trips_and_rejects_bad_bytes() {
        let weights = [1u8, 2, 3, 4, 5, 6];
        let bias = [7u8; 8];
        let multiplier = [8u8; 8];
        let shift = [9u8, 10];
        let layer = QLayer {
            inputs: 3,
            outputs: 2,
            activation: Activation::Relu,
            weights: &weights,
            bias: &bias,
            multiplier: &multiplier,
            shift: &shift,
            table: &[],
        };
        let mut bytes = [0u8; 64];
        let mut len = 0;
        layer.encode(|b| {
            bytes[len..len + b.len()].copy_from_slice(b);
            len += b.len();
        });
        // Header 3, 0, 2, 0, relu = 1; then 6 + 8 + 8 + 2 bytes of tables.
        assert_eq!(len, LAYER_HEADER + 24);
        assert_eq!(bytes[..LAYER_HEADER], [3, 0, 2, 0, 1]);
        let mut rest = &bytes[..len];
        let back = QLayer::decode(&mut rest, 0).unwrap();
        assert!(rest.is_empty());
        assert_eq!(
            (back.inputs, back.outputs, back.activation),
            (3, 2, Activation::Relu)
        );
        assert_eq!(back.weights, &weights);
        assert_eq!(back.bias, &bias);
        assert_eq!(back.multiplier, &multiplier);
        assert_eq!(back.shift, &shift);
        let mut short = &bytes[..len - 1];
        assert_eq!(
            QLayer::decode(&mut short, 2).err(),
            Some(MlpError::Shape(2))
        );
        let mut unknown = bytes;
        unknown[4] = 7;
        assert!(QLayer::decode(&mut &unknown[..len], 0).is_err());
        let mut empty_out = bytes;
        empty_out[2] = 0;
        assert!(QLayer::decode(&mut &empty_out[..len], 0).is_err());
    }
}
