//! Work spread over threads, its results in order whatever their number.

/// `f(item)` for every item, each on a thread of its own (one item: on this
/// one); the results in the items' order. A panic in one is raised here.
pub fn each<T: Send, R: Send>(items: Vec<T>, f: impl Fn(T) -> R + Sync) -> Vec<R> {
    if items.len() <= 1 {
        return items.into_iter().map(f).collect();
    }
    let f = &f;
    std::thread::scope(|scope| {
        let handles: Vec<_> = (items.into_iter())
            .map(|item| scope.spawn(move || f(item)))
            .collect();
        (handles.into_iter())
            .map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect()
    })
}

/// `f(k)` for k in 0..count on `threads` threads, k dealt round-robin; the
/// results in k's order.
pub fn indexed<R: Send>(count: usize, threads: usize, f: impl Fn(usize) -> R + Sync) -> Vec<R> {
    let threads = threads.clamp(1, count.max(1));
    let dealt = each((0..threads).collect(), |t| {
        (t..count)
            .step_by(threads)
            .map(|k| (k, f(k)))
            .collect::<Vec<_>>()
    });
    let mut all: Vec<(usize, R)> = dealt.into_iter().flatten().collect();
    all.sort_by_key(|(k, _)| *k);
    all.into_iter().map(|(_, r)| r).collect()
}

#[cfg(test)]
mod tests {
    #[test]
    fn results_in_order_on_any_number_of_threads() {
        let one = super::indexed(37, 1, |k| k * k);
        for threads in [2, 3, 8, 64] {
            assert_eq!(super::indexed(37, threads, |k| k * k), one);
        }
        assert_eq!(one[6], 36);
        assert_eq!(super::each(vec![3, 1, 2], |x| 10 * x), vec![30, 10, 20]);
        assert!(super::indexed(0, 4, |k| k).is_empty());
    }
}
