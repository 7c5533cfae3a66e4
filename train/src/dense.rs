//! One dense layer's three products — the forward pass `y += x·Wᵀ`, the
//! weight gradient `dW = δᵀ·x` and the input gradient `δ_prev = δ·W` —
//! by `matrixmultiply`'s sgemm, or row by row for narrow layers.
//!
//! Why a hand-written path: a critic's last layer has one output, and
//! sgemm packs both operands and pads that one column to its kernel's
//! width before it multiplies, so the three products of a 960 × 128 ·
//! 128 × 1 layer cost about what a 9-wide one does (a profile of a VDPPO
//! run put 21 % of its time in packing). Row by row, the forward pass is
//! one dot product per row and output and the two gradients are `axpy`s
//! over contiguous rows: no packing, no padding. Measured with `cargo run
//! --release -p dvg-bench --bin train_step` (both kernels on the same
//! layers, bench/results/train_step.json, `narrow_layers`): row by row is
//! 3–4× faster at one output and slower from 9 outputs on (0.6× there,
//! 0.2× at 128 — sgemm's register blocking wins once a row of x is reused
//! across outputs), so only single-output layers take it — and calls on
//! a few rows (one state at a time in evaluation: there sgemm packs a
//! whole weight matrix to use it once; 4–6× at one row). The two differ
//! only in the order of their f32 sums (tested against an f64 product).

/// How a layer's products are computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernel {
    /// `matrixmultiply::sgemm`.
    Sgemm,
    /// Dot products and `axpy`s row by row.
    RowWise,
}

/// Layers with at most this many outputs take [`Kernel::RowWise`]:
/// there sgemm's packing and padding cost more than its blocking saves
/// (bench/train_step's `narrow_layers` has the crossing, between 1 and 9).
pub const ROW_WISE_MAX_OUTPUTS: usize = 1;

/// Calls on at most this many rows take [`Kernel::RowWise`] at every
/// width ([`Kernel::for_shape`]): sgemm packs the whole weight matrix to
/// use it on a few rows (bench/train_step: row by row 4.1× faster at one
/// row and 512 outputs, 1.2× at four rows, 0.33× at sixteen).
pub const ROW_WISE_MAX_ROWS: usize = 4;

impl Kernel {
    /// The kernel for `rows` rows of a layer with `outputs` outputs. For
    /// callers that never split a batch by rows (a split batch's parts
    /// would otherwise round differently from the whole): the LSTM.
    pub fn for_shape(rows: usize, outputs: usize) -> Kernel {
        if rows <= ROW_WISE_MAX_ROWS {
            Kernel::RowWise
        } else {
            Kernel::for_outputs(outputs)
        }
    }

    /// The kernel for a layer with `outputs` outputs.
    pub fn for_outputs(outputs: usize) -> Kernel {
        if outputs <= ROW_WISE_MAX_OUTPUTS {
            Kernel::RowWise
        } else {
            Kernel::Sgemm
        }
    }
}

/// `y` (rows × o) += `x` (rows × i) · Wᵀ, with `w` the o × i weights,
/// row-major.
pub fn forward(
    kernel: Kernel,
    x: &[f32],
    rows: usize,
    i: usize,
    w: &[f32],
    o: usize,
    y: &mut [f32],
) {
    match kernel {
        Kernel::Sgemm => sgemm(
            rows,
            i,
            o,
            (x, i as isize, 1),
            (w, 1, i as isize),
            1.0,
            (y, o as isize),
        ),
        Kernel::RowWise => {
            for (xr, yr) in x.chunks_exact(i).zip(y.chunks_exact_mut(o)).take(rows) {
                for (yj, wj) in yr.iter_mut().zip(w.chunks_exact(i)) {
                    *yj += dot(xr, wj);
                }
            }
        }
    }
}

/// `gw` (o × i) = δᵀ (o × rows) · `x` (rows × i), overwriting `gw`.
pub fn weight_grad(
    kernel: Kernel,
    delta: &[f32],
    x: &[f32],
    rows: usize,
    i: usize,
    o: usize,
    gw: &mut [f32],
) {
    match kernel {
        Kernel::Sgemm => sgemm(
            o,
            rows,
            i,
            (delta, 1, o as isize),
            (x, i as isize, 1),
            0.0,
            (gw, i as isize),
        ),
        Kernel::RowWise => {
            gw[..o * i].fill(0.0);
            for (dr, xr) in delta.chunks_exact(o).zip(x.chunks_exact(i)).take(rows) {
                for (&d, gj) in dr.iter().zip(gw.chunks_exact_mut(i)) {
                    axpy(d, xr, gj);
                }
            }
        }
    }
}

/// `prev` (rows × i) = δ (rows × o) · `w` (o × i), overwriting `prev`.
pub fn input_grad(
    kernel: Kernel,
    delta: &[f32],
    w: &[f32],
    rows: usize,
    i: usize,
    o: usize,
    prev: &mut [f32],
) {
    match kernel {
        Kernel::Sgemm => sgemm(
            rows,
            o,
            i,
            (delta, o as isize, 1),
            (w, i as isize, 1),
            0.0,
            (prev, i as isize),
        ),
        Kernel::RowWise => {
            prev[..rows * i].fill(0.0);
            for (dr, pr) in delta
                .chunks_exact(o)
                .zip(prev.chunks_exact_mut(i))
                .take(rows)
            {
                for (&d, wj) in dr.iter().zip(w.chunks_exact(i)) {
                    axpy(d, wj, pr);
                }
            }
        }
    }
}

/// Σ a·b over eight running sums, so the loop vectorises (a single
/// running f32 sum cannot be reordered by the compiler).
#[inline]
fn dot(a: &[f32], b: &[f32]) -> f32 {
    const LANES: usize = 8;
    let mut acc = [0.0f32; LANES];
    let whole = a.len().min(b.len()) / LANES * LANES;
    let ((a8, a_tail), (b8, b_tail)) = (a.split_at(whole), b.split_at(whole));
    for (ca, cb) in a8.chunks_exact(LANES).zip(b8.chunks_exact(LANES)) {
        for l in 0..LANES {
            acc[l] += ca[l] * cb[l];
        }
    }
    let tail: f32 = a_tail.iter().zip(b_tail).map(|(x, y)| x * y).sum();
    let (lo, hi) = acc.split_at(LANES / 2);
    let mut half = [0.0f32; LANES / 2];
    for l in 0..LANES / 2 {
        half[l] = lo[l] + hi[l];
    }
    (half[0] + half[2]) + (half[1] + half[3]) + tail
}

/// `y += d · x`.
#[inline]
fn axpy(d: f32, x: &[f32], y: &mut [f32]) {
    for (yk, &xk) in y.iter_mut().zip(x) {
        *yk += d * xk;
    }
}

/// `c` (m × n, row stride `c.1`) = `beta`·c + a (m × k) · b (k × n), the
/// operands given with their row and column strides.
pub(crate) fn sgemm(
    m: usize,
    k: usize,
    n: usize,
    a: (&[f32], isize, isize),
    b: (&[f32], isize, isize),
    beta: f32,
    c: (&mut [f32], isize),
) {
    if m == 0 || n == 0 {
        return;
    }
    // Bounds: the callers pass row-major buffers of exactly these shapes.
    debug_assert!(c.0.len() >= m * n);
    // SAFETY: `a` is m×k, `b` k×n and `c` m×n with the given strides, all
    // inside their slices (checked by the callers' shapes).
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            1.0,
            a.0.as_ptr(),
            a.1,
            a.2,
            b.0.as_ptr(),
            b.1,
            b.2,
            beta,
            c.0.as_mut_ptr(),
            c.1,
            1,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic values in [-1, 1).
    fn values(n: usize, seed: usize) -> Vec<f32> {
        (0..n)
            .map(|k| ((k * 7919 + seed * 104_729) % 2000) as f32 / 1000.0 - 1.0)
            .collect()
    }

    /// The three products in f64, by their definitions, one element at a
    /// time: the reference both kernels are checked against.
    fn reference(
        x: &[f32],
        w: &[f32],
        delta: &[f32],
        rows: usize,
        i: usize,
        o: usize,
    ) -> [Vec<f64>; 3] {
        let mut y = vec![0.0; rows * o];
        let mut gw = vec![0.0; o * i];
        let mut prev = vec![0.0; rows * i];
        for r in 0..rows {
            for j in 0..o {
                for k in 0..i {
                    let (xv, wv, dv) = (
                        f64::from(x[r * i + k]),
                        f64::from(w[j * i + k]),
                        f64::from(delta[r * o + j]),
                    );
                    y[r * o + j] += xv * wv;
                    gw[j * i + k] += dv * xv;
                    prev[r * i + k] += dv * wv;
                }
            }
        }
        [y, gw, prev]
    }

    #[test]
    fn both_kernels_compute_the_products_by_definition() {
        // Widths on both sides of the switch, an odd input count (the
        // dot product's tail) and a row count sgemm blocks unevenly.
        for &(rows, i, o) in &[
            (37, 128, 1),
            (37, 128, 9),
            (5, 13, 16),
            (37, 20, 17),
            (64, 128, 36),
        ] {
            let (x, w, delta) = (values(rows * i, 1), values(o * i, 2), values(rows * o, 3));
            let [y_ref, gw_ref, prev_ref] = reference(&x, &w, &delta, rows, i, o);
            for kernel in [Kernel::Sgemm, Kernel::RowWise] {
                // `forward` adds to y: start from a known bias of 0.5.
                let mut y = vec![0.5f32; rows * o];
                forward(kernel, &x, rows, i, &w, o, &mut y);
                // Garbage in the outputs the gradients overwrite.
                let mut gw = vec![7.0f32; o * i];
                weight_grad(kernel, &delta, &x, rows, i, o, &mut gw);
                let mut prev = vec![-3.0f32; rows * i];
                input_grad(kernel, &delta, &w, rows, i, o, &mut prev);
                let close = |got: &[f32], want: &[f64], offset: f64, what: &str| {
                    assert_eq!(got.len(), want.len());
                    for (g, w) in got.iter().zip(want) {
                        let w = w + offset;
                        assert!(
                            (f64::from(*g) - w).abs() <= 1e-4 * (1.0 + w.abs()),
                            "{kernel:?} {what} ({rows}, {i}, {o}): {g} vs {w}"
                        );
                    }
                };
                close(&y, &y_ref, 0.5, "forward");
                close(&gw, &gw_ref, 0.0, "weight gradient");
                close(&prev, &prev_ref, 0.0, "input gradient");
            }
        }
    }

    #[test]
    fn single_output_layers_and_few_rows_take_the_row_wise_kernel() {
        assert_eq!(Kernel::for_outputs(1), Kernel::RowWise);
        assert_eq!(Kernel::for_outputs(2), Kernel::Sgemm);
        assert_eq!(Kernel::for_outputs(9), Kernel::Sgemm);
        assert_eq!(Kernel::for_outputs(128), Kernel::Sgemm);
        assert_eq!(Kernel::for_shape(4, 512), Kernel::RowWise);
        assert_eq!(Kernel::for_shape(5, 512), Kernel::Sgemm);
        assert_eq!(Kernel::for_shape(960, 1), Kernel::RowWise);
    }
}
