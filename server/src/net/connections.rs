//! The open connections of both listeners: a cap below the descriptor
//! limit, each connection's requests in flight, and eviction. When the cap
//! is reached, a new connection takes the place of the connection idle the
//! longest, so a crowd of idle clients cannot lock out a health probe or a
//! working vehicle; only when every connection is busy is the new one refused.

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};
use tokio::sync::Notify;

pub struct Connections {
    cap: usize,
    epoch: Instant,
    next_id: AtomicU64,
    open: Mutex<HashMap<u64, Arc<ConnState>>>,
}

/// One connection's activity, shared by its task and its requests.
pub struct ConnState {
    in_flight: AtomicUsize,
    /// Milliseconds since `Connections::epoch` of the last request start or end.
    last_active_ms: AtomicU64,
    evicted: Notify,
    epoch: Instant,
}

impl ConnState {
    fn now_ms(&self) -> u64 {
        self.epoch.elapsed().as_millis() as u64
    }

    fn touch(&self) {
        self.last_active_ms.store(self.now_ms(), Ordering::Relaxed);
    }

    /// How long no request has been in flight (zero while one is).
    pub fn idle_for(&self) -> Duration {
        if self.in_flight.load(Ordering::Acquire) > 0 {
            return Duration::ZERO;
        }
        let last = self.last_active_ms.load(Ordering::Relaxed);
        Duration::from_millis(self.now_ms().saturating_sub(last))
    }

    /// Resolves once this connection has been chosen to make room.
    pub async fn evicted(&self) {
        self.evicted.notified().await
    }
}

/// A request in flight on a connection; dropped when its response body ends.
pub struct RequestGuard(Arc<ConnState>);

impl RequestGuard {
    pub fn new(conn: &Arc<ConnState>) -> RequestGuard {
        conn.in_flight.fetch_add(1, Ordering::AcqRel);
        conn.touch();
        RequestGuard(Arc::clone(conn))
    }
}

impl Drop for RequestGuard {
    fn drop(&mut self) {
        self.0.touch();
        self.0.in_flight.fetch_sub(1, Ordering::AcqRel);
    }
}

/// An admitted connection; leaving the registry when dropped.
pub struct ConnHandle {
    conns: Arc<Connections>,
    id: u64,
    pub state: Arc<ConnState>,
    /// Whether admitting this connection closed an idle one (the cap was reached).
    pub evicted_another: bool,
}

impl Drop for ConnHandle {
    fn drop(&mut self) {
        self.conns.lock().remove(&self.id);
    }
}

/// Why `admit` refused.
#[derive(Debug, PartialEq, Eq)]
pub struct Full;

impl Connections {
    pub fn new(cap: usize) -> Arc<Connections> {
        Arc::new(Connections {
            cap: cap.max(1),
            epoch: Instant::now(),
            next_id: AtomicU64::new(0),
            open: Mutex::new(HashMap::new()),
        })
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<u64, Arc<ConnState>>> {
        // The map stays consistent whatever panicked while holding it.
        self.open.lock().unwrap_or_else(PoisonError::into_inner)
    }

    pub fn cap(&self) -> usize {
        self.cap
    }

    pub fn count(&self) -> usize {
        self.lock().len()
    }

    /// Register a new connection. At the cap, the connection idle the
    /// longest is told to close and the new one admitted in its place; if
    /// none is idle, the new one is refused.
    pub fn admit(self: &Arc<Self>) -> Result<ConnHandle, Full> {
        let mut open = self.lock();
        let at_cap = open.len() >= self.cap;
        if at_cap {
            let victim = open
                .iter()
                .filter(|(_, c)| c.in_flight.load(Ordering::Acquire) == 0)
                .min_by_key(|(_, c)| c.last_active_ms.load(Ordering::Relaxed))
                .map(|(id, _)| *id);
            match victim.and_then(|id| open.remove(&id)) {
                // notify_one stores a permit, so a task not yet waiting still sees it.
                Some(c) => c.evicted.notify_one(),
                None => return Err(Full),
            }
        }
        let id = self.next_id.fetch_add(1, Ordering::Relaxed);
        let state = Arc::new(ConnState {
            in_flight: AtomicUsize::new(0),
            last_active_ms: AtomicU64::new(self.epoch.elapsed().as_millis() as u64),
            evicted: Notify::new(),
            epoch: self.epoch,
        });
        open.insert(id, Arc::clone(&state));
        Ok(ConnHandle {
            conns: Arc::clone(self),
            id,
            state,
            evicted_another: at_cap,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn at_the_cap_the_longest_idle_connection_makes_room() {
        let conns = Connections::new(2);
        let a = conns.admit().unwrap();
        std::thread::sleep(Duration::from_millis(5));
        let b = conns.admit().unwrap();
        let _busy = RequestGuard::new(&b.state);
        assert!(!a.evicted_another && !b.evicted_another);
        let c = conns.admit().unwrap();
        assert_eq!(conns.count(), 2, "a was evicted");
        assert!(c.evicted_another);
        // a's eviction notice is stored even though nobody waited yet.
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_time()
            .build()
            .unwrap();
        rt.block_on(async {
            tokio::time::timeout(Duration::from_secs(5), a.state.evicted())
                .await
                .expect("a is told to close");
        });
        // b is busy and c is idle: c makes room next.
        let d = conns.admit().unwrap();
        assert_eq!(conns.count(), 2);
        let _busy_d = RequestGuard::new(&d.state);
        assert_eq!(conns.admit().err(), Some(Full), "every connection is busy");
        drop((a, c));
    }

    #[test]
    fn idle_time_counts_from_the_last_request() {
        let conns = Connections::new(4);
        let a = conns.admit().unwrap();
        let guard = RequestGuard::new(&a.state);
        std::thread::sleep(Duration::from_millis(20));
        assert_eq!(a.state.idle_for(), Duration::ZERO, "a request is in flight");
        drop(guard);
        std::thread::sleep(Duration::from_millis(20));
        assert!(a.state.idle_for() >= Duration::from_millis(15));
        drop(a);
        assert_eq!(conns.count(), 0);
    }
}
