//! Prometheus metrics, written by hand: a request counter and latency
//! histogram per transport and route (fed by [`MetricsLayer`]), lookup
//! outcomes (fed by the application), and gauges the caller reads from the
//! store at scrape time (passed to [`Metrics::render`]).
//!
//! Requests go through one `Mutex<HashMap>`: this is not the lookup hot path,
//! and the critical section is a hash lookup and three additions (the bucket
//! is found before locking). Lookup outcomes, counted per state of a batch,
//! are plain atomics.

mod histogram;
mod layer;
mod render;

#[cfg(test)]
mod exposition_check;

use std::collections::{BTreeMap, HashMap};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, PoisonError};

pub use histogram::BUCKETS;
pub use layer::{MetricsLayer, MetricsService, ResponseFuture};

use histogram::Histogram;
use render::{bound_label, header, sample};

/// `Content-Type` of [`Metrics::render`]'s output, for the `/metrics` handler.
pub const CONTENT_TYPE: &str = "text/plain; version=0.0.4; charset=utf-8";

/// All process-wide metrics. `Send + Sync`; share it as `Arc<Metrics>`.
#[derive(Debug, Default)]
pub struct Metrics {
    /// transport -> route -> stats. Nested, keyed by owned strings, so that a
    /// request finds its entry from `&str` and only a route's first request
    /// allocates.
    requests: Mutex<HashMap<String, HashMap<String, RouteStats>>>,
    lookups_confident: AtomicU64,
    lookups_not_confident: AtomicU64,
    /// (transport, reason) -> requests refused before a handler saw them.
    denied: Mutex<BTreeMap<(String, &'static str), u64>>,
}

/// Why a request or connection was refused before reaching a handler.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DeniedReason {
    Unauthenticated,
    Forbidden,
    Overloaded,
    TooLarge,
    UnsupportedMediaType,
    QueueFull,
    WatchStreamsFull,
    ConnectionCap,
    Timeout,
    Conflict,
}

impl DeniedReason {
    pub fn as_str(self) -> &'static str {
        match self {
            DeniedReason::Unauthenticated => "unauthenticated",
            DeniedReason::Forbidden => "forbidden",
            DeniedReason::Overloaded => "overloaded",
            DeniedReason::TooLarge => "too_large",
            DeniedReason::UnsupportedMediaType => "unsupported_media_type",
            DeniedReason::QueueFull => "queue_full",
            DeniedReason::WatchStreamsFull => "watch_streams_full",
            DeniedReason::ConnectionCap => "connection_cap",
            DeniedReason::Timeout => "timeout",
            DeniedReason::Conflict => "conflict",
        }
    }
}

#[derive(Clone, Debug, Default)]
struct RouteStats {
    duration: Histogram,
    by_status: HashMap<String, u64>,
}

/// Values known to the caller at scrape time (store and index sizes, jobs);
/// rendered as gauges next to the counters.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Gauges {
    pub maneuvers: u64,
    pub primitives: u64,
    /// `(state, count)`, any order; a state given twice is summed.
    pub jobs_by_state: Vec<(String, u64)>,
    pub index_maneuvers: u64,
}

impl Metrics {
    pub fn new() -> Self {
        Self::default()
    }

    /// One finished request: transport "http" or "grpc"; route = axum's
    /// matched path template or the gRPC method path; status = HTTP status
    /// code as text or gRPC code name.
    pub fn observe_request(&self, transport: &str, route: &str, status: &str, seconds: f64) {
        let slot = histogram::slot(seconds);
        // A panic elsewhere while holding the lock leaves the counts
        // consistent (each update is a few additions), so keep counting.
        let mut requests = self.requests.lock().unwrap_or_else(PoisonError::into_inner);
        let stats = entry(entry(&mut requests, transport), route);
        stats.duration.record(slot);
        *entry(&mut stats.by_status, status) += 1;
    }

    /// Lookups answered (each state of a batch counts), split by confident or not.
    pub fn observe_lookups(&self, confident: u64, not_confident: u64) {
        // Relaxed: independent monotonic counters, read only for display.
        self.lookups_confident.fetch_add(confident, Ordering::Relaxed);
        self.lookups_not_confident.fetch_add(not_confident, Ordering::Relaxed);
    }

    /// A request or connection refused before a handler saw it.
    pub fn observe_denied(&self, transport: &str, reason: DeniedReason) {
        let mut denied = self.denied.lock().unwrap_or_else(PoisonError::into_inner);
        *denied.entry((transport.to_string(), reason.as_str())).or_insert(0) += 1;
    }

    /// Prometheus text exposition format 0.0.4 of everything, plus `gauges`.
    /// Families in a fixed order, series sorted by their labels.
    pub fn render(&self, gauges: &Gauges) -> String {
        let routes = self.snapshot();
        let mut out = String::with_capacity(1024 + routes.len() * 2048);

        header(
            &mut out,
            "swoop_requests_total",
            "counter",
            "Requests finished, by transport, route and status (HTTP status code or gRPC code name).",
        );
        for (transport, route, stats) in &routes {
            let mut statuses: Vec<_> = stats.by_status.iter().collect();
            statuses.sort();
            for (status, n) in statuses {
                let labels = [("transport", transport.as_str()), ("route", route), ("status", status)];
                sample(&mut out, "swoop_requests_total", &labels, *n);
            }
        }

        header(
            &mut out,
            "swoop_request_duration_seconds",
            "histogram",
            "Time from receiving a request to its response headers, in seconds.",
        );
        for (transport, route, stats) in &routes {
            let h = &stats.duration;
            for (le, n) in h.cumulative() {
                let le = bound_label(le);
                let labels = [("transport", transport.as_str()), ("route", route), ("le", &le)];
                sample(&mut out, "swoop_request_duration_seconds_bucket", &labels, n);
            }
            let labels = [("transport", transport.as_str()), ("route", route), ("le", "+Inf")];
            sample(&mut out, "swoop_request_duration_seconds_bucket", &labels, h.count());
            let labels = &labels[..2];
            sample(&mut out, "swoop_request_duration_seconds_sum", labels, h.sum());
            sample(&mut out, "swoop_request_duration_seconds_count", labels, h.count());
        }

        header(
            &mut out,
            "swoop_lookups_total",
            "counter",
            "States looked up, by whether the library answered with confidence.",
        );
        let confident = self.lookups_confident.load(Ordering::Relaxed);
        let not_confident = self.lookups_not_confident.load(Ordering::Relaxed);
        sample(&mut out, "swoop_lookups_total", &[("result", "confident")], confident);
        sample(
            &mut out,
            "swoop_lookups_total",
            &[("result", "not_confident")],
            not_confident,
        );

        header(
            &mut out,
            "swoop_requests_denied_total",
            "counter",
            "Requests and connections refused before a handler saw them, by transport and reason.",
        );
        let denied = self.denied.lock().unwrap_or_else(PoisonError::into_inner).clone();
        for ((transport, reason), n) in &denied {
            sample(
                &mut out,
                "swoop_requests_denied_total",
                &[("transport", transport.as_str()), ("reason", reason)],
                *n,
            );
        }

        let plain_gauges = [
            (
                "swoop_library_maneuvers",
                "Maneuvers in the library store.",
                gauges.maneuvers,
            ),
            (
                "swoop_library_primitives",
                "Motion primitives in the library store.",
                gauges.primitives,
            ),
            (
                "swoop_index_maneuvers",
                "Maneuvers loaded in the in-memory state index.",
                gauges.index_maneuvers,
            ),
        ];
        for (name, help, value) in plain_gauges {
            header(&mut out, name, "gauge", help);
            sample(&mut out, name, &[], value);
        }

        header(&mut out, "swoop_jobs", "gauge", "Training jobs, by state.");
        let mut jobs: BTreeMap<&str, u64> = BTreeMap::new();
        for (state, n) in &gauges.jobs_by_state {
            *jobs.entry(state).or_default() += n;
        }
        for (state, n) in jobs {
            sample(&mut out, "swoop_jobs", &[("state", state)], n);
        }

        out
    }

    /// Copies the request stats out, sorted by (transport, route), so the
    /// lock is not held while formatting.
    fn snapshot(&self) -> Vec<(String, String, RouteStats)> {
        let mut routes: Vec<_> = {
            let requests = self.requests.lock().unwrap_or_else(PoisonError::into_inner);
            requests
                .iter()
                .flat_map(|(t, by_route)| by_route.iter().map(|(r, s)| (t.clone(), r.clone(), s.clone())))
                .collect()
        };
        routes.sort_by(|a, b| (&a.0, &a.1).cmp(&(&b.0, &b.1)));
        routes
    }
}

/// `map[key]`, inserted as default on first use; looks up by `&str` so the
/// common case (key present) does not allocate.
fn entry<'m, V: Default>(map: &'m mut HashMap<String, V>, key: &str) -> &'m mut V {
    if !map.contains_key(key) {
        map.insert(key.to_owned(), V::default());
    }
    map.get_mut(key).expect("inserted above")
}

#[cfg(test)]
mod tests {
    use super::exposition_check::{parse, Family};
    use super::*;
    use std::sync::Arc;

    fn family<'a>(families: &'a [Family], name: &str) -> &'a Family {
        families
            .iter()
            .find(|f| f.name == name)
            .unwrap_or_else(|| panic!("no family {name}"))
    }

    #[test]
    fn denials_are_counted_by_transport_and_reason() {
        let m = Metrics::new();
        m.observe_denied("http", DeniedReason::Unauthenticated);
        m.observe_denied("http", DeniedReason::Unauthenticated);
        m.observe_denied("grpc", DeniedReason::Overloaded);
        let text = m.render(&Gauges::default());
        assert!(
            text.contains("swoop_requests_denied_total{transport=\"http\",reason=\"unauthenticated\"} 2"),
            "{text}"
        );
        assert!(
            text.contains("swoop_requests_denied_total{transport=\"grpc\",reason=\"overloaded\"} 1"),
            "{text}"
        );
        parse(&text).unwrap();
    }

    #[test]
    fn empty_metrics_render_every_family() {
        let text = Metrics::new().render(&Gauges::default());
        let families = parse(&text).unwrap();
        let names: Vec<(&str, &str)> = families.iter().map(|f| (f.name.as_str(), f.kind.as_str())).collect();
        assert_eq!(
            names,
            [
                ("swoop_requests_total", "counter"),
                ("swoop_request_duration_seconds", "histogram"),
                ("swoop_lookups_total", "counter"),
                ("swoop_requests_denied_total", "counter"),
                ("swoop_library_maneuvers", "gauge"),
                ("swoop_library_primitives", "gauge"),
                ("swoop_index_maneuvers", "gauge"),
                ("swoop_jobs", "gauge"),
            ]
        );
        assert!(families.iter().all(|f| !f.help.is_empty()));
        assert_eq!(
            family(&families, "swoop_lookups_total").samples.len(),
            2,
            "both results, even at 0"
        );
    }

    #[test]
    fn render_is_valid_and_counts_add_up() {
        let m = Metrics::new();
        let observations = [
            ("http", "/v1/maneuvers/{id}", "200", 0.0004),
            ("http", "/v1/maneuvers/{id}", "200", 0.003),
            ("http", "/v1/maneuvers/{id}", "404", 0.0007),
            ("http", "unmatched", "404", 0.0001),
            ("grpc", "/swoop.v1.LibraryService/Lookup", "OK", 0.02),
            ("grpc", "/swoop.v1.LibraryService/Lookup", "INVALID_ARGUMENT", 12.0),
            ("http", "/odd\"route\\\n", "500", 0.3),
        ];
        for (t, r, s, secs) in observations {
            m.observe_request(t, r, s, secs);
        }
        m.observe_lookups(5, 2);
        m.observe_lookups(1, 0);
        let gauges = Gauges {
            maneuvers: 3,
            primitives: 40,
            jobs_by_state: vec![("running".into(), 1), ("done".into(), 4), ("running".into(), 1)],
            index_maneuvers: 3,
        };
        let text = m.render(&gauges);
        let families = parse(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));

        // Each series' _count and _sum equal the observations it was given.
        let hist = family(&families, "swoop_request_duration_seconds");
        for s in hist.samples.iter().filter(|s| s.name.ends_with("_count")) {
            let (t, r) = (s.label("transport").unwrap(), s.label("route").unwrap());
            let mine: Vec<f64> = observations
                .iter()
                .filter(|o| o.0 == t && o.1 == r)
                .map(|o| o.3)
                .collect();
            assert_eq!(s.value, mine.len() as f64, "{t} {r}");
            let sum = hist
                .samples
                .iter()
                .find(|x| x.name.ends_with("_sum") && x.labels == s.labels)
                .unwrap();
            assert!((sum.value - mine.iter().sum::<f64>()).abs() < 1e-12);
        }
        let counts: f64 = hist
            .samples
            .iter()
            .filter(|s| s.name.ends_with("_count"))
            .map(|s| s.value)
            .sum();
        assert_eq!(counts, observations.len() as f64);
        let total: f64 = family(&families, "swoop_requests_total")
            .samples
            .iter()
            .map(|s| s.value)
            .sum();
        assert_eq!(total, observations.len() as f64);

        // The escaped route reads back as given.
        assert!(hist.samples.iter().any(|s| s.label("route") == Some("/odd\"route\\\n")));

        let lookups = &family(&families, "swoop_lookups_total").samples;
        assert_eq!((lookups[0].label("result"), lookups[0].value), (Some("confident"), 6.0));
        assert_eq!(
            (lookups[1].label("result"), lookups[1].value),
            (Some("not_confident"), 2.0)
        );

        let jobs: Vec<_> = family(&families, "swoop_jobs")
            .samples
            .iter()
            .map(|s| (s.label("state").unwrap().to_owned(), s.value))
            .collect();
        assert_eq!(jobs, [("done".to_owned(), 4.0), ("running".to_owned(), 2.0)]);
        assert_eq!(family(&families, "swoop_library_primitives").samples[0].value, 40.0);
    }

    #[test]
    fn output_is_sorted_and_exact() {
        let m = Metrics::new();
        // Inserted out of order: rendering sorts by transport, route, status.
        m.observe_request("http", "/b", "500", 0.002);
        m.observe_request("grpc", "/z.S/M", "OK", 0.0001);
        m.observe_request("http", "/a", "200", 7.0);
        m.observe_request("http", "/b", "200", 0.002);
        let text = m.render(&Gauges::default());
        let counters: Vec<&str> = text.lines().filter(|l| l.starts_with("swoop_requests_total")).collect();
        assert_eq!(
            counters,
            [
                r#"swoop_requests_total{transport="grpc",route="/z.S/M",status="OK"} 1"#,
                r#"swoop_requests_total{transport="http",route="/a",status="200"} 1"#,
                r#"swoop_requests_total{transport="http",route="/b",status="200"} 1"#,
                r#"swoop_requests_total{transport="http",route="/b",status="500"} 1"#,
            ]
        );
        let a: Vec<&str> = text
            .lines()
            .filter(|l| l.contains(r#"route="/a""#) && !l.contains("_total"))
            .collect();
        let expected: Vec<String> = BUCKETS
            .iter()
            .map(|le| {
                let n = if *le >= 7.0 { 1 } else { 0 };
                format!(r#"swoop_request_duration_seconds_bucket{{transport="http",route="/a",le="{le}"}} {n}"#)
            })
            .chain([
                r#"swoop_request_duration_seconds_bucket{transport="http",route="/a",le="+Inf"} 1"#.to_owned(),
                r#"swoop_request_duration_seconds_sum{transport="http",route="/a"} 7"#.to_owned(),
                r#"swoop_request_duration_seconds_count{transport="http",route="/a"} 1"#.to_owned(),
            ])
            .collect();
        assert_eq!(a, expected);
        assert_eq!(text, m.render(&Gauges::default()), "deterministic");
    }

    #[test]
    fn concurrent_observations_are_all_counted() {
        let m = Arc::new(Metrics::new());
        let threads: Vec<_> = (0..4)
            .map(|t| {
                let m = Arc::clone(&m);
                std::thread::spawn(move || {
                    for i in 0..500 {
                        let route = if i % 2 == 0 { "/even" } else { "/odd" };
                        m.observe_request("http", route, if t % 2 == 0 { "200" } else { "503" }, 0.001);
                        m.observe_lookups(1, 1);
                    }
                })
            })
            .collect();
        for t in threads {
            t.join().unwrap();
        }
        let families = parse(&m.render(&Gauges::default())).unwrap();
        let total: f64 = family(&families, "swoop_requests_total")
            .samples
            .iter()
            .map(|s| s.value)
            .sum();
        assert_eq!(total, 2000.0);
        let lookups: f64 = family(&families, "swoop_lookups_total")
            .samples
            .iter()
            .map(|s| s.value)
            .sum();
        assert_eq!(lookups, 4000.0);
    }

    #[test]
    fn metrics_are_shareable() {
        fn send_sync<T: Send + Sync + 'static>() {}
        send_sync::<Metrics>();
        send_sync::<MetricsLayer>();
    }
}
