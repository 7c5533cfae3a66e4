//! The fast DP sweep on grids: values laid out on the map padded by one
//! wall cell on every side, walls held at −∞ (a move into a wall stays put,
//! and "stay" is always an action, so a wall never wins the max), and the
//! five-action max as a five-point stencil. Each row is updated at once
//! (vectorised) from the freshly updated row before it, sweeping down and
//! up in turn; bands of rows run on persistent threads that swap halo rows
//! between sweeps. A state's stamp orders its last change after every
//! value it read, which the executive uses for progress tie-breaking.
//!
//! Written by hand because no crate does min/max stencils with fixed-point
//! detection; `bench/dp_throughput` measures it against the per-state
//! Gauss-Seidel reference solver in the same run.

use dvg_sim::grid::GridWorld;

/// Grids smaller than this use one thread (spawning costs more than it saves).
const PARALLEL_CELLS: usize = 16_384;

/// The Bellman operator a sweep applies, with `m = max` over the five
/// successors' old values.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Operator {
    /// `max(r, min(q, m))`, least fixed point from `r`.
    ReachAvoid,
    /// `min(max(r, m), q)`, least fixed point from `min(r, q)`.
    HjrReachAvoid,
    /// `min(q, m)`, greatest fixed point from `q`.
    Avoid,
}

/// Per-state values ↔ the padded layout.
pub(crate) struct Layout {
    width: usize,
    height: usize,
    cell_of_state: Vec<usize>,
}

impl Layout {
    pub(crate) fn new(world: &GridWorld) -> Self {
        let width = world.map.cols + 2;
        let height = world.map.rows + 2;
        let cell_of_state = (0..world.num_states() as u32)
            .map(|s| {
                let (r, c) = world.position(s);
                (r + 1) * width + (c + 1)
            })
            .collect();
        Layout {
            width,
            height,
            cell_of_state,
        }
    }

    fn pad(&self, per_state: &[f64]) -> Vec<f64> {
        let mut out = vec![f64::NEG_INFINITY; self.width * self.height];
        for (s, &cell) in self.cell_of_state.iter().enumerate() {
            out[cell] = per_state[s];
        }
        out
    }

    fn unpad<T: Copy>(&self, padded: &[T]) -> Vec<T> {
        self.cell_of_state
            .iter()
            .map(|&cell| padded[cell])
            .collect()
    }
}

#[inline(always)]
fn max(a: f64, b: f64) -> f64 {
    if a > b {
        a
    } else {
        b
    }
}

#[inline(always)]
fn min(a: f64, b: f64) -> f64 {
    if a < b {
        a
    } else {
        b
    }
}

/// Updates one padded row in place from the rows above and below (the
/// row's own old values feed left, right and stay). Returns whether it
/// changed; changed cells get `stamp`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn update_row(
    op: Operator,
    r: &[f64],
    q: &[f64],
    up: &[f64],
    mid: &mut [f64],
    down: &[f64],
    stamps: &mut [u64],
    tmp: &mut [f64],
    stamp: u64,
) -> bool {
    match op {
        Operator::ReachAvoid => row_kernel(r, q, up, mid, down, stamps, tmp, stamp, |r, q, m| {
            max(r, min(q, m))
        }),
        Operator::HjrReachAvoid => {
            row_kernel(r, q, up, mid, down, stamps, tmp, stamp, |r, q, m| {
                min(max(r, m), q)
            })
        }
        Operator::Avoid => row_kernel(r, q, up, mid, down, stamps, tmp, stamp, |_, q, m| min(q, m)),
    }
}

/// The row update for one operator, written as zipped iterators so that it
/// vectorises.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn row_kernel(
    r: &[f64],
    q: &[f64],
    up: &[f64],
    mid: &mut [f64],
    down: &[f64],
    stamps: &mut [u64],
    tmp: &mut [f64],
    stamp: u64,
    f: impl Fn(f64, f64, f64) -> f64,
) -> bool {
    let w = mid.len();
    let inner = 1..w - 1;
    for ((((((t, &rr), &qq), &u), &d), win), _) in tmp[inner.clone()]
        .iter_mut()
        .zip(&r[inner.clone()])
        .zip(&q[inner.clone()])
        .zip(&up[inner.clone()])
        .zip(&down[inner.clone()])
        .zip(mid.windows(3))
        .zip(0..w)
    {
        let m = max(max(max(win[0], win[1]), max(win[2], u)), d);
        *t = f(rr, qq, m);
    }
    let mut changed = false;
    for ((v, s), &t) in mid[inner.clone()]
        .iter_mut()
        .zip(&mut stamps[inner.clone()])
        .zip(&tmp[inner])
    {
        let differs = t != *v;
        changed |= differs;
        *s = if differs { stamp } else { *s };
        *v = t;
    }
    changed
}

/// A sense-reversing barrier that spins (sweeps take tens of microseconds;
/// a sleeping barrier's wake-up costs as much), yielding after a while so
/// that an oversubscribed machine still makes progress.
struct SpinBarrier {
    count: std::sync::atomic::AtomicUsize,
    sense: std::sync::atomic::AtomicBool,
    n: usize,
}

impl SpinBarrier {
    fn new(n: usize) -> Self {
        SpinBarrier {
            count: std::sync::atomic::AtomicUsize::new(0),
            sense: std::sync::atomic::AtomicBool::new(false),
            n,
        }
    }

    /// `local` is the caller's own sense, flipped on every wait.
    fn wait(&self, local: &mut bool) {
        use std::sync::atomic::Ordering;
        *local = !*local;
        if self.count.fetch_add(1, Ordering::AcqRel) + 1 == self.n {
            self.count.store(0, Ordering::Relaxed);
            self.sense.store(*local, Ordering::Release);
            return;
        }
        let mut spins = 0u32;
        while self.sense.load(Ordering::Acquire) != *local {
            spins = spins.saturating_add(1);
            if spins < 20_000 {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
    }
}

/// One band of rows with a halo row above and below, owned by one worker.
struct Band {
    /// First padded row of the band (its halo is the row before).
    start: usize,
    rows: usize,
    r: Vec<f64>,
    q: Vec<f64>,
    v: Vec<f64>,
    stamps: Vec<u64>,
}

impl Band {
    /// One sweep, top-down on odd sweeps and bottom-up on even ones, each
    /// row reading the freshly updated row before it. A cell's stamp orders
    /// updates: every input it read was written at an earlier stamp.
    fn sweep(&mut self, op: Operator, w: usize, sweep: u64, height: u64, tmp: &mut [f64]) -> bool {
        let mut changed = false;
        let down = sweep % 2 == 1;
        for rank in 0..self.rows {
            let k = if down { rank + 1 } else { self.rows - rank };
            let stamp = sweep * height + rank as u64;
            let (before, rest) = self.v.split_at_mut(k * w);
            let (mid, after) = rest.split_at_mut(w);
            let up = &before[(k - 1) * w..];
            let below = &after[..w];
            let range = k * w..(k + 1) * w;
            changed |= update_row(
                op,
                &self.r[range.clone()],
                &self.q[range.clone()],
                up,
                mid,
                below,
                &mut self.stamps[range],
                tmp,
                stamp,
            );
        }
        changed
    }
}

/// The fixed point of `op` from its initial values; returns per-state
/// values, stamps (0 if never changed) and the sweep count. Bands of rows
/// run on persistent threads that swap halo rows between sweeps.
pub(crate) fn fixed_point(
    layout: &Layout,
    op: Operator,
    r: &[f64],
    q: &[f64],
    threads: usize,
) -> (Vec<f64>, Vec<u64>, usize) {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Mutex;

    let (w, h) = (layout.width, layout.height);
    let (rp, qp) = (layout.pad(r), layout.pad(q));
    let init: Vec<f64> = match op {
        Operator::ReachAvoid => rp.clone(),
        Operator::HjrReachAvoid => rp.iter().zip(&qp).map(|(&a, &b)| min(a, b)).collect(),
        Operator::Avoid => qp.clone(),
    };
    let interior = h - 2;
    let threads = if w * h < PARALLEL_CELLS {
        1
    } else {
        threads.clamp(1, interior.max(1))
    };
    let per = interior.div_ceil(threads);
    let mut bands: Vec<Band> = Vec::new();
    let mut start = 1;
    while start < h - 1 {
        let rows = per.min(h - 1 - start);
        let span = (start - 1) * w..(start + rows + 1) * w;
        bands.push(Band {
            start,
            rows,
            r: rp[span.clone()].to_vec(),
            q: qp[span.clone()].to_vec(),
            v: init[span].to_vec(),
            stamps: vec![0; (rows + 2) * w],
        });
        start += rows;
    }
    let n_bands = bands.len();
    // Published first and last rows of each band, and the sweep's verdict
    // (two flags used alternately, so one can be reset while the other is read).
    let edges: Vec<Mutex<(Vec<f64>, Vec<f64>)>> = (0..n_bands)
        .map(|_| Mutex::new((vec![0.0; w], vec![0.0; w])))
        .collect();
    let flags = [AtomicBool::new(false), AtomicBool::new(false)];
    let barrier = SpinBarrier::new(n_bands);
    let height = h as u64;
    let work = |k: usize, band: &mut Band| -> usize {
        let mut tmp = vec![0.0; w];
        let mut sense = false;
        let mut sweep: u64 = 0;
        loop {
            sweep += 1;
            let changed = band.sweep(op, w, sweep, height, &mut tmp);
            if n_bands == 1 {
                if !changed {
                    return sweep as usize;
                }
                continue;
            }
            let p = (sweep % 2) as usize;
            {
                let mut e = edges[k].lock().unwrap_or_else(|e| e.into_inner());
                e.0.copy_from_slice(&band.v[w..2 * w]);
                e.1.copy_from_slice(&band.v[band.rows * w..(band.rows + 1) * w]);
            }
            if changed {
                flags[p].store(true, Ordering::Release);
            }
            barrier.wait(&mut sense);
            if k > 0 {
                let e = edges[k - 1].lock().unwrap_or_else(|e| e.into_inner());
                band.v[..w].copy_from_slice(&e.1);
            }
            if k + 1 < n_bands {
                let e = edges[k + 1].lock().unwrap_or_else(|e| e.into_inner());
                let last = (band.rows + 1) * w;
                band.v[last..last + w].copy_from_slice(&e.0);
            }
            if k == 0 {
                flags[1 - p].store(false, Ordering::Release);
            }
            barrier.wait(&mut sense);
            if !flags[p].load(Ordering::Acquire) {
                return sweep as usize;
            }
        }
    };
    let sweeps = if n_bands == 1 {
        work(0, &mut bands[0])
    } else {
        std::thread::scope(|scope| {
            let handles: Vec<_> = bands
                .iter_mut()
                .enumerate()
                .map(|(k, band)| {
                    let work = &work;
                    scope.spawn(move || work(k, band))
                })
                .collect();
            handles
                .into_iter()
                .map(|hd| hd.join().unwrap_or(0))
                .max()
                .unwrap_or(0)
        })
    };
    let mut v = vec![f64::NEG_INFINITY; w * h];
    let mut stamps = vec![0u64; w * h];
    for b in &bands {
        let dst = b.start * w..(b.start + b.rows) * w;
        let src = w..(b.rows + 1) * w;
        v[dst.clone()].copy_from_slice(&b.v[src.clone()]);
        stamps[dst].copy_from_slice(&b.stamps[src]);
    }
    (layout.unpad(&v), layout.unpad(&stamps), sweeps)
}
