//! Rendered trajectories kept in memory: a least-recently-used cache
//! bounded by the bytes it holds (`gaitd serve --trajectory-cache-mb`),
//! with single-flight misses: concurrent requests for the same trajectory
//! that is not cached wait for one render instead of each rendering it.
//!
//! A hit costs a lock and a reference count: no store read, no
//! evaluation slot, no copy of the body (the cached [`Bytes`] is shared
//! with every response that sends it). The gzip coding is made once, on
//! the first request that accepts it, and kept with the entry; each
//! entry's weight reserves room for it (half the body), so the budget
//! holds either way. Only trajectories of at most
//! [`MAX_CACHED_SAMPLES`] samples are rendered whole and cached (a few
//! MB each); larger ones, up to the service's limit, stay streamed a chunk
//! at a time, so that a miss never holds tens of MB and a slow client
//! never pins a large buffer. An entry larger than the whole budget is
//! served but not kept.
//!
//! [`Bytes`]: axum::body::Bytes

use std::collections::HashMap;
use std::future::Future;
use std::sync::{Arc, Mutex};

use lru::LruCache;
use tokio::sync::OnceCell;

use super::trajectory_render::{Rendered, TrajectoryKey};

/// Default of `--trajectory-cache-mb`: the budget of rendered bodies, MiB.
pub const DEFAULT_TRAJECTORY_CACHE_MB: u32 = 256;

/// Largest trajectory (in samples) rendered whole and cached; larger ones
/// are streamed. At 76 columns of about 20 bytes a sample, 10,000 samples
/// are about 15 MB of CSV or JSON (500 Hz over 2 strides of the reference
/// orbits is 1,000 to 3,000 samples).
pub const MAX_CACHED_SAMPLES: f64 = 10_000.0;

/// One render in flight, shared by the requests that wait for it.
type Flight = Arc<OnceCell<Arc<Rendered>>>;

struct Inner {
    entries: LruCache<TrajectoryKey, Arc<Rendered>>,
    /// Sum of the entries' [`Rendered::weight`].
    bytes: usize,
    flights: HashMap<TrajectoryKey, Flight>,
}

/// The cache; share it behind an `Arc`.
pub struct TrajectoryCache {
    budget: usize,
    inner: Mutex<Inner>,
}

impl TrajectoryCache {
    /// A cache of at most `budget` bytes (0: nothing is kept, concurrent
    /// identical misses still render once).
    pub fn new(budget: usize) -> Self {
        TrajectoryCache {
            budget,
            inner: Mutex::new(Inner {
                entries: LruCache::unbounded(),
                bytes: 0,
                flights: HashMap::new(),
            }),
        }
    }

    /// A cache of `megabytes` MiB.
    pub fn with_megabytes(megabytes: u32) -> Self {
        TrajectoryCache::new((megabytes as usize).saturating_mul(1 << 20))
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        // Every critical section leaves the maps consistent.
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The cached trajectory, marked most recently used.
    pub fn get(&self, key: &TrajectoryKey) -> Option<Arc<Rendered>> {
        self.lock().entries.get(key).cloned()
    }

    /// Bytes held now, and the budget.
    pub fn usage(&self) -> (usize, usize) {
        (self.lock().bytes, self.budget)
    }

    /// Number of cached trajectories.
    pub fn len(&self) -> usize {
        self.lock().entries.len()
    }

    /// Whether nothing is cached.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Keeps `rendered`, evicting the least recently used entries to stay
    /// within the budget; one larger than the budget is not kept.
    pub fn insert(&self, key: TrajectoryKey, rendered: Arc<Rendered>) {
        let weight = rendered.weight();
        if weight > self.budget {
            return;
        }
        let mut inner = self.lock();
        if let Some(old) = inner.entries.pop(&key) {
            inner.bytes -= old.weight();
        }
        while inner.bytes + weight > self.budget {
            match inner.entries.pop_lru() {
                Some((_, old)) => inner.bytes -= old.weight(),
                None => break,
            }
        }
        inner.bytes += weight;
        inner.entries.push(key, rendered);
    }

    /// The cached trajectory, or the one `render` makes: while a render of
    /// `key` is in flight, other callers wait for it instead of starting
    /// their own (if it fails or its caller goes away, the next waiter
    /// renders). A successful render is kept.
    pub async fn get_or_render<F, Fut, E>(&self, key: TrajectoryKey, render: F) -> Result<Arc<Rendered>, E>
    where
        F: FnOnce() -> Fut,
        Fut: Future<Output = Result<Rendered, E>>,
    {
        let flight = {
            let mut inner = self.lock();
            if let Some(hit) = inner.entries.get(&key) {
                return Ok(hit.clone());
            }
            inner.flights.entry(key).or_default().clone()
        };
        let leave = Leave {
            cache: self,
            key,
            flight,
        };
        let mut rendered_here = false;
        let rendered = leave
            .flight
            .get_or_try_init(|| async {
                rendered_here = true;
                render().await.map(Arc::new)
            })
            .await?
            .clone();
        if rendered_here {
            self.insert(key, rendered.clone());
        }
        Ok(rendered)
    }
}

/// Removes a finished (or abandoned, with nobody else waiting) flight
/// from the map when its caller is done.
struct Leave<'a> {
    cache: &'a TrajectoryCache,
    key: TrajectoryKey,
    flight: Flight,
}

impl Drop for Leave<'_> {
    fn drop(&mut self) {
        let mut inner = self.cache.lock();
        let ours = inner
            .flights
            .get(&self.key)
            .is_some_and(|f| Arc::ptr_eq(f, &self.flight));
        // Two references: the map's and this one.
        if ours && (self.flight.initialized() || Arc::strong_count(&self.flight) <= 2) {
            inner.flights.remove(&self.key);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::trajectory_render::{Format, TrajectoryRequest};
    use super::*;
    use axum::http::HeaderValue;
    use std::sync::atomic::{AtomicUsize, Ordering};

    fn key(orbit_id: i64) -> TrajectoryKey {
        TrajectoryRequest {
            orbit_id,
            rate_hz: 500.0,
            strides: 1,
            grid: gaitd_core::trajectory::Grid::Uniform,
            looped: false,
            scaling: None,
            format: Format::Csv,
            joints: None,
        }
        .key()
    }

    fn rendered(size: usize) -> Arc<Rendered> {
        Arc::new(Rendered::new(
            HeaderValue::from_static("\"t\""),
            Format::Csv,
            vec![b'x'; size].into(),
        ))
    }

    #[test]
    fn eviction_keeps_the_bytes_within_the_budget() {
        let weight = rendered(1000).weight();
        let cache = TrajectoryCache::new(3 * weight + weight / 2);
        for id in 0..3 {
            cache.insert(key(id), rendered(1000));
        }
        assert_eq!(cache.len(), 3);
        assert_eq!(cache.usage().0, 3 * weight);
        // 0 is used, so 1 is the least recently used and goes first.
        assert!(cache.get(&key(0)).is_some());
        cache.insert(key(3), rendered(1000));
        assert_eq!(cache.len(), 3);
        assert!(cache.get(&key(1)).is_none());
        assert!(cache.get(&key(0)).is_some() && cache.get(&key(3)).is_some());
        // A large entry evicts as many as it needs: 0 and 3 were there, 0
        // the least recently used.
        cache.insert(key(4), rendered(2000));
        let (bytes, budget) = cache.usage();
        assert!(bytes <= budget, "{bytes} > {budget}");
        assert_eq!(bytes, rendered(2000).weight() + weight);
        assert!(cache.get(&key(0)).is_none() && cache.get(&key(3)).is_some());
        // One over the whole budget is not kept, and evicts nothing.
        assert!(rendered(5000).weight() > 3 * weight + weight / 2);
        cache.insert(key(5), rendered(5000));
        assert!(cache.get(&key(5)).is_none());
        assert!(cache.get(&key(4)).is_some());
        // Replacing an entry counts it once.
        cache.insert(key(4), rendered(2000));
        assert_eq!(cache.usage().0, bytes);
        assert_eq!(cache.len(), 2);
        // A budget of nothing keeps nothing.
        let none = TrajectoryCache::new(0);
        none.insert(key(0), rendered(1));
        assert!(none.is_empty() && none.usage() == (0, 0));
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn concurrent_identical_misses_render_once() {
        let cache = Arc::new(TrajectoryCache::with_megabytes(1));
        let renders = Arc::new(AtomicUsize::new(0));
        let mut tasks = Vec::new();
        for _ in 0..8 {
            let (cache, renders) = (cache.clone(), renders.clone());
            tasks.push(tokio::spawn(async move {
                cache
                    .get_or_render(key(1), || async {
                        renders.fetch_add(1, Ordering::SeqCst);
                        tokio::time::sleep(std::time::Duration::from_millis(100)).await;
                        Ok::<_, ()>(Arc::into_inner(rendered(10)).expect("sole owner"))
                    })
                    .await
                    .unwrap()
            }));
        }
        for task in tasks {
            assert_eq!(task.await.unwrap().body.len(), 10);
        }
        assert_eq!(renders.load(Ordering::SeqCst), 1);
        assert!(cache.get(&key(1)).is_some());
        assert!(cache.lock().flights.is_empty());
        // A failed render is not kept, and the next caller renders again.
        let failed = cache.get_or_render(key(2), || async { Err::<Rendered, _>("no") }).await;
        assert_eq!(failed.unwrap_err(), "no");
        assert!(cache.lock().flights.is_empty() && cache.get(&key(2)).is_none());
        let again = cache
            .get_or_render(key(2), || async {
                Ok::<_, ()>(Arc::into_inner(rendered(3)).expect("sole owner"))
            })
            .await;
        assert_eq!(again.unwrap().body.len(), 3);
    }
}
