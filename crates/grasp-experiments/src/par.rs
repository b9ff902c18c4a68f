//! The one way the drivers run work in parallel: `jobs` workers take the next seed of a
//! range until it is used up, and the results come back in seed order, so the numbers
//! never depend on the number of workers or on which finished first.
//!
//! [`map_seeds`] runs a synchronous job on scoped threads; [`map_seeds_async`] runs an
//! async job (an episode against a policy bank) on tokio tasks.

use std::future::Future;
use std::ops::Range;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// Runs `f` on every seed of `seeds` on `jobs` threads (at least one) and returns the
/// results in seed order; the first error stops the workers and is returned.
///
/// # Errors
///
/// The first error `f` returns.
pub fn map_seeds<T, E, F>(seeds: Range<u64>, jobs: usize, f: F) -> Result<Vec<T>, E>
where
    T: Send,
    E: Send,
    F: Fn(u64) -> Result<T, E> + Sync,
{
    let next = AtomicU64::new(seeds.start);
    let stop = AtomicBool::new(false);
    let done = Mutex::new(Vec::new());
    let first_error = Mutex::new(None);
    std::thread::scope(|s| {
        for _ in 0..jobs.max(1) {
            s.spawn(|| loop {
                if stop.load(Ordering::Relaxed) {
                    return;
                }
                let seed = next.fetch_add(1, Ordering::Relaxed);
                if seed >= seeds.end {
                    return;
                }
                match f(seed) {
                    Ok(t) => done.lock().unwrap().push((seed, t)),
                    Err(e) => {
                        stop.store(true, Ordering::Relaxed);
                        first_error.lock().unwrap().get_or_insert((seed, e));
                        return;
                    }
                }
            });
        }
    });
    if let Some((_, e)) = first_error.into_inner().unwrap() {
        return Err(e);
    }
    Ok(in_seed_order(done.into_inner().unwrap()))
}

/// Runs the async `f` on every seed of `seeds` on `jobs` tokio tasks (at least one) of
/// the current runtime and returns the results in seed order; the first error is
/// returned (a panicking task gives `E::from(JoinError)`).
///
/// # Errors
///
/// The first error a task returns; `E::from(JoinError)` when one panics.
pub async fn map_seeds_async<T, E, F, Fut>(
    seeds: Range<u64>,
    jobs: usize,
    f: F,
) -> Result<Vec<T>, E>
where
    T: Send + 'static,
    E: Send + 'static + From<tokio::task::JoinError>,
    F: Fn(u64) -> Fut + Send + Sync + 'static,
    Fut: Future<Output = Result<T, E>> + Send + 'static,
{
    let next = Arc::new(AtomicU64::new(seeds.start));
    let stop = Arc::new(AtomicBool::new(false));
    let f = Arc::new(f);
    let end = seeds.end;
    let tasks: Vec<_> = (0..jobs.max(1))
        .map(|_| {
            let (next, stop, f) = (next.clone(), stop.clone(), f.clone());
            tokio::spawn(async move {
                let mut done = Vec::new();
                loop {
                    if stop.load(Ordering::Relaxed) {
                        return Ok(done);
                    }
                    let seed = next.fetch_add(1, Ordering::Relaxed);
                    if seed >= end {
                        return Ok(done);
                    }
                    match f(seed).await {
                        Ok(t) => done.push((seed, t)),
                        Err(e) => {
                            stop.store(true, Ordering::Relaxed);
                            return Err(e);
                        }
                    }
                }
            })
        })
        .collect();
    let mut all = Vec::new();
    let mut first_error = None;
    for t in tasks {
        match t.await.map_err(E::from).and_then(|r| r) {
            Ok(done) => all.extend(done),
            Err(e) => {
                first_error.get_or_insert(e);
            }
        }
    }
    match first_error {
        Some(e) => Err(e),
        None => Ok(in_seed_order(all)),
    }
}

/// Starts a simulated policy bank for one episode on a free local port, its skill
/// outcomes seeded from `base` and the episode's `seed`, so an episode's outcomes do not
/// depend on the episodes running beside it.
///
/// # Errors
///
/// [`Error`](crate::Error) when the bank cannot be built or its server cannot start
/// ([`Error::BankStart`](crate::Error::BankStart)).
pub async fn episode_bank(
    outcomes: grasp_sim::OutcomeModel,
    base: u64,
    seed: u64,
    never_done: bool,
) -> crate::error::Result<grasp_openpi::ServerHandle> {
    let mixed = base ^ grasp_sim::rng::SimRng::stream(seed, "bench/bank").next_u64();
    grasp_sim_robot::episode::serve_sim_bank(
        outcomes,
        mixed,
        never_done,
        std::net::SocketAddr::from(([127, 0, 0, 1], 0)),
    )
    .await
    .map_err(|e| crate::error::Error::BankStart(Box::new(e)))
}

fn in_seed_order<T>(mut v: Vec<(u64, T)>) -> Vec<T> {
    v.sort_by_key(|(seed, _)| *seed);
    v.into_iter().map(|(_, t)| t).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_in_seed_order_for_any_number_of_threads() {
        let one = map_seeds(3..40, 1, |s| Ok::<_, ()>(s * s)).unwrap();
        let four = map_seeds(3..40, 4, |s| Ok::<_, ()>(s * s)).unwrap();
        assert_eq!(one, (3..40).map(|s| s * s).collect::<Vec<_>>());
        assert_eq!(one, four);
    }

    #[test]
    fn an_error_is_returned() {
        let r = map_seeds(0..100, 3, |s| if s == 7 { Err(s) } else { Ok(s) });
        assert_eq!(r, Err(7));
    }

    #[derive(Debug, PartialEq)]
    struct E(String);
    impl From<tokio::task::JoinError> for E {
        fn from(e: tokio::task::JoinError) -> Self {
            E(e.to_string())
        }
    }

    #[test]
    fn async_results_come_in_seed_order() {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .build()
            .unwrap();
        let r = rt
            .block_on(map_seeds_async(0..30, 3, |s| async move {
                tokio::task::yield_now().await;
                Ok::<_, E>(s + 1)
            }))
            .unwrap();
        assert_eq!(r, (1..31).collect::<Vec<_>>());
        let e = rt.block_on(map_seeds_async(0..30, 3, |s| async move {
            if s == 5 {
                Err(E("five".into()))
            } else {
                Ok(s)
            }
        }));
        assert_eq!(e, Err(E("five".into())));
    }
}
