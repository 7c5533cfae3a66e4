//! Steps a batch split into parts (consecutive environments, each part
//! holding its slices of the batch's arrays) on up to `threads` threads.
//! Each environment is stepped by exactly one part, so results do not
//! depend on the split.

/// Runs `step` on every part: in this thread when `threads` ≤ 1, else one
/// scoped thread per part.
pub(crate) fn step_parts<P: Send>(
    parts: impl Iterator<Item = P>,
    threads: usize,
    step: impl Fn(P) + Sync,
) {
    if threads <= 1 {
        parts.for_each(step);
        return;
    }
    let step = &step;
    std::thread::scope(|s| {
        for part in parts {
            s.spawn(move || step(part));
        }
    });
}
