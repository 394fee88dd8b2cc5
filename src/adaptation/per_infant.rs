//! The tools that evaluate every infant (`sim`, `study`) run each on a thread of its own:
//! each infant's work is seeded on its own, so the results are the same in any order.

use contingency_model::profile::Profile;

/// `work` for each of `profiles`, one thread each, the results in the order of `profiles`.
/// A thread's panic goes on in the caller.
pub fn per_infant<T: Send>(profiles: &[Profile], work: impl Fn(&Profile) -> T + Sync) -> Vec<T> {
    let work = &work;
    std::thread::scope(|scope| {
        let running: Vec<_> = profiles
            .iter()
            .map(|profile| scope.spawn(move || work(profile)))
            .collect();
        join_all(running)
    })
}

/// The results of `running`, in order; a thread's panic goes on in the caller.
pub fn join_all<T>(running: Vec<std::thread::ScopedJoinHandle<'_, T>>) -> Vec<T> {
    running
        .into_iter()
        .map(|t| {
            t.join()
                .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
        })
        .collect()
}
