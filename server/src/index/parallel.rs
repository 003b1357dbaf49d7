//! Work split over the cores for a large build (a whole library at start
//! is a million states): scoped threads, results in input order, a
//! thread's panic resumed in its caller.

/// `f(chunk, first)` for each of up to `threads` chunks of `items` (`first`:
/// the index of its first item), on a thread each; the results in order.
pub(crate) fn in_parallel<T: Sync, R: Send>(
    items: &[T],
    threads: usize,
    f: impl Fn(&[T], usize) -> R + Sync,
) -> Vec<R> {
    let len = items.len().div_ceil(threads.max(1)).max(1);
    if threads <= 1 || items.len() <= len {
        return vec![f(items, 0)];
    }
    std::thread::scope(|scope| {
        let f = &f;
        let running: Vec<_> = items
            .chunks(len)
            .enumerate()
            .map(|(k, chunk)| scope.spawn(move || f(chunk, k * len)))
            .collect();
        running.into_iter().map(join_thread).collect()
    })
}

/// `work` on a thread of `scope` when `parallel`, else right here (done by the [`join`]).
pub(crate) fn spawn_if<'scope, R: Send + 'scope>(
    scope: &'scope std::thread::Scope<'scope, '_>,
    parallel: bool,
    work: impl FnOnce() -> R + Send + 'scope,
) -> Pending<'scope, R> {
    if parallel {
        Pending::Running(scope.spawn(work))
    } else {
        Pending::Done(work())
    }
}

pub(crate) enum Pending<'scope, R> {
    Running(std::thread::ScopedJoinHandle<'scope, R>),
    Done(R),
}

pub(crate) fn join<R>(pending: Pending<'_, R>) -> R {
    match pending {
        Pending::Running(handle) => join_thread(handle),
        Pending::Done(r) => r,
    }
}

/// A build thread's result; its panic goes on in the caller.
fn join_thread<R>(handle: std::thread::ScopedJoinHandle<'_, R>) -> R {
    handle.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_come_back_in_order_with_their_first_index_on_any_thread_count() {
        let items: Vec<u32> = (0..1001).collect();
        for threads in [0, 1, 2, 3, 8] {
            let runs = in_parallel(&items, threads, |chunk, first| (first, chunk.to_vec()));
            let mut at = 0;
            for (first, chunk) in &runs {
                assert_eq!(*first, at, "{threads} threads");
                at += chunk.len();
            }
            assert_eq!(runs.len(), threads.clamp(1, 8));
            assert_eq!(runs.into_iter().flat_map(|(_, c)| c).collect::<Vec<_>>(), items);
        }
        assert_eq!(in_parallel(&[] as &[u32], 4, |c, f| (f, c.len())), vec![(0, 0)]);
    }

    #[test]
    fn a_threads_panic_goes_on_in_the_caller_and_work_runs_here_when_not_parallel() {
        let result =
            std::panic::catch_unwind(|| in_parallel(&[1, 2, 3, 4], 2, |c, _| assert!(c[0] < 3, "chunk {c:?}")));
        assert!(result.is_err());
        let here = std::thread::current().id();
        let ran_on = std::thread::scope(|scope| {
            let (a, b) = (
                spawn_if(scope, false, || std::thread::current().id()),
                spawn_if(scope, true, || std::thread::current().id()),
            );
            (join(a), join(b))
        });
        assert_eq!(ran_on.0, here);
        assert_ne!(ran_on.1, here);
    }
}
