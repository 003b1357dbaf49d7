//! Prometheus metrics on `prometheus-client`: request counts and latencies
//! per transport and route (fed by [`MetricsLayer`]), lookup outcomes (fed by
//! the application), denied requests (fed by the auth and limit middleware),
//! and gauges the caller reads from the store at scrape time (passed to
//! [`Metrics::render`]).
//!
//! Counters and histograms live in one [`Registry`] owned by [`Metrics`]; the
//! gauges are put in a registry of their own at each scrape, so a scrape is
//! read-only and two concurrent scrapes cannot mix their values.

mod layer;

#[cfg(test)]
mod check;

use prometheus_client::encoding::prometheus_text;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::Histogram;
use prometheus_client::registry::Registry;
use std::sync::atomic::AtomicU64;

pub use layer::{MetricsLayer, MetricsService, ResponseFuture};

/// `Content-Type` of [`Metrics::render`]'s output (Prometheus text 0.0.4),
/// for the `/metrics` handler.
pub const CONTENT_TYPE: &str = prometheus_text::CONTENT_TYPE;

/// Upper bounds (seconds) of `swoop_request_duration_seconds`, +Inf implied.
/// From half a millisecond (a warm index lookup) to ten seconds (a large
/// batch or a slow store), roughly 1-2.5-5 per decade.
pub const BUCKETS: [f64; 14] = [
    0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0,
];

/// Why a request was turned away before the application saw it: the
/// `reason` label of `swoop_requests_denied_total`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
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
    pub const ALL: [DeniedReason; 10] = [
        DeniedReason::Unauthenticated,
        DeniedReason::Forbidden,
        DeniedReason::Overloaded,
        DeniedReason::TooLarge,
        DeniedReason::UnsupportedMediaType,
        DeniedReason::QueueFull,
        DeniedReason::WatchStreamsFull,
        DeniedReason::ConnectionCap,
        DeniedReason::Timeout,
        DeniedReason::Conflict,
    ];

    /// The reason a label value names.
    pub fn parse(label: &str) -> Option<DeniedReason> {
        DeniedReason::ALL.into_iter().find(|r| r.as_str() == label)
    }

    /// The label value, snake_case.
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

/// A label set: `(name, value)` pairs in exposition order.
type Labels<const N: usize> = [(&'static str, String); N];

/// A gauge of a count; a count never goes negative.
type CountGauge = Gauge<u64, AtomicU64>;

/// All process-wide metrics. `Send + Sync`; share it as `Arc<Metrics>`.
#[derive(Debug)]
pub struct Metrics {
    registry: Registry,
    requests: Family<Labels<3>, Counter>,
    durations: Family<Labels<2>, Histogram>,
    /// Handles onto the two `swoop_lookups_total` series, so counting a
    /// lookup is one atomic add with no label look-up.
    lookups_confident: Counter,
    lookups_not_confident: Counter,
    denied: Family<Labels<2>, Counter>,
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

impl Default for Metrics {
    fn default() -> Self {
        Self::new()
    }
}

impl Metrics {
    pub fn new() -> Self {
        let mut registry = Registry::default();
        let requests = Family::default();
        registry.register(
            "swoop_requests",
            "Requests finished, by transport, route and status (HTTP status code or gRPC code name)",
            requests.clone(),
        );
        let durations: Family<_, Histogram> = Family::new_with_constructor(|| Histogram::new(BUCKETS));
        registry.register(
            "swoop_request_duration_seconds",
            "Time from receiving a request to its response headers, in seconds",
            durations.clone(),
        );
        let lookups = Family::<Labels<1>, Counter>::default();
        registry.register(
            "swoop_lookups",
            "States looked up, by whether the library answered with confidence",
            lookups.clone(),
        );
        let denied = Family::default();
        registry.register(
            "swoop_requests_denied",
            "Requests turned away before the application, by transport and reason",
            denied.clone(),
        );
        Self {
            registry,
            requests,
            durations,
            // Created here so both series show, at 0, from the first scrape.
            lookups_confident: lookups.get_or_create_owned(&[("result", "confident".into())]),
            lookups_not_confident: lookups.get_or_create_owned(&[("result", "not_confident".into())]),
            denied,
        }
    }

    /// One finished request: transport "http" or "grpc"; route = axum's
    /// matched path template or the gRPC method path; status = HTTP status
    /// code as text or gRPC code name.
    pub fn observe_request(&self, transport: &str, route: &str, status: &str, seconds: f64) {
        let (transport, route) = (("transport", transport.to_owned()), ("route", route.to_owned()));
        let labels = [transport, route, ("status", status.to_owned())];
        self.requests.get_or_create(&labels).inc();
        let [transport, route, _] = labels;
        // A negative or NaN duration cannot come from a clock; clamp it to 0
        // rather than poison `_sum`.
        self.durations
            .get_or_create(&[transport, route])
            .observe(seconds.max(0.0));
    }

    /// Lookups answered (each state of a batch counts), split by confident or not.
    pub fn observe_lookups(&self, confident: u64, not_confident: u64) {
        self.lookups_confident.inc_by(confident);
        self.lookups_not_confident.inc_by(not_confident);
    }

    /// One request refused by middleware (auth, limits) before any handler.
    pub fn observe_denied(&self, transport: &str, reason: DeniedReason) {
        let labels = [
            ("transport", transport.to_owned()),
            ("reason", reason.as_str().to_owned()),
        ];
        self.denied.get_or_create(&labels).inc();
    }

    /// Prometheus text exposition format 0.0.4 of everything, plus `gauges`.
    /// Families come in a fixed order; series within a family in no order.
    pub fn render(&self, gauges: &Gauges) -> String {
        let mut out = String::with_capacity(4096);
        for registry in [&self.registry, &gauge_registry(gauges)] {
            prometheus_text::encode(&mut out, registry).expect("writing to a String cannot fail");
        }
        out
    }
}

/// The scrape-time gauges, in a registry of their own.
fn gauge_registry(gauges: &Gauges) -> Registry {
    let mut registry = Registry::default();
    let plain = [
        (
            "swoop_library_maneuvers",
            "Maneuvers in the library store",
            gauges.maneuvers,
        ),
        (
            "swoop_library_primitives",
            "Motion primitives in the library store",
            gauges.primitives,
        ),
        (
            "swoop_index_maneuvers",
            "Maneuvers loaded in the in-memory state index",
            gauges.index_maneuvers,
        ),
    ];
    for (name, help, value) in plain {
        let gauge = CountGauge::default();
        gauge.set(value);
        registry.register(name, help, gauge);
    }
    let jobs = Family::<Labels<1>, CountGauge>::default();
    for (state, n) in &gauges.jobs_by_state {
        jobs.get_or_create(&[("state", state.clone())]).inc_by(*n);
    }
    registry.register("swoop_jobs", "Training jobs, by state", jobs);
    registry
}

#[cfg(test)]
mod tests {
    use super::check::parse;
    use super::*;
    use std::sync::Arc;

    #[test]
    fn families_come_in_a_fixed_order() {
        // prometheus-client leaves a family out until it has a series.
        let e = parse(&Metrics::new().render(&Gauges::default())).unwrap();
        let names: Vec<&str> = e.families.iter().map(|(n, _)| n.as_str()).collect();
        let gauges = [
            "swoop_library_maneuvers",
            "swoop_library_primitives",
            "swoop_index_maneuvers",
        ];
        assert_eq!(names, [&["swoop_lookups_total"][..], &gauges].concat());
        assert_eq!(e.count("swoop_lookups_total"), 2, "both results, even at 0");

        let m = Metrics::new();
        m.observe_denied("http", DeniedReason::TooLarge);
        m.observe_request("http", "/", "200", 0.1);
        let jobs = vec![("queued".into(), 0)];
        let e = parse(&m.render(&Gauges {
            jobs_by_state: jobs,
            ..Gauges::default()
        }))
        .unwrap();
        let kinds: Vec<(&str, &str)> = e.families.iter().map(|(n, k)| (n.as_str(), k.as_str())).collect();
        let counters = [
            ("swoop_requests_total", "counter"),
            ("swoop_request_duration_seconds", "histogram"),
            ("swoop_lookups_total", "counter"),
            ("swoop_requests_denied_total", "counter"),
        ];
        let gauges: Vec<_> = gauges.iter().chain(&["swoop_jobs"]).map(|n| (*n, "gauge")).collect();
        assert_eq!(kinds, [&counters[..], &gauges].concat());
        assert_eq!(
            e.sum("swoop_jobs", &[("state", "queued")]),
            0.0,
            "a state at 0 is shown"
        );
    }

    #[test]
    fn counts_histograms_and_gauges_add_up() {
        let m = Metrics::new();
        let observations = [
            ("http", "/v1/maneuvers/{id}", "200", 0.0004),
            ("http", "/v1/maneuvers/{id}", "200", 0.003),
            ("http", "/v1/maneuvers/{id}", "404", 0.0007),
            ("grpc", "/swoop.v1.LibraryService/Lookup", "OK", 0.02),
            ("grpc", "/swoop.v1.LibraryService/Lookup", "INVALID_ARGUMENT", 12.0),
            ("http", "/odd\"route\\\n", "500", 0.3),
            ("http", "/a", "200", 7.0),
            ("http", "/a", "200", -1.0),
            ("http", "/a", "200", f64::NAN),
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
        let e = parse(&text).unwrap_or_else(|err| panic!("{err}\n{text}"));

        assert_eq!(e.sum("swoop_requests_total", &[]), observations.len() as f64);
        let route = [("transport", "http"), ("route", "/v1/maneuvers/{id}")];
        assert_eq!(
            e.sum("swoop_requests_total", &[route[0], route[1], ("status", "200")]),
            2.0
        );
        assert_eq!(
            e.sum("swoop_requests_total", &[route[0], route[1], ("status", "404")]),
            1.0
        );
        assert_eq!(e.sum("swoop_request_duration_seconds_count", &route), 3.0);
        assert!((e.sum("swoop_request_duration_seconds_sum", &route) - 0.0041).abs() < 1e-12);
        // The escaped route reads back as given.
        assert_eq!(e.sum("swoop_requests_total", &[("route", "/odd\"route\\\n")]), 1.0);

        // Every bound spelled as in BUCKETS, cumulative and inclusive;
        // impossible durations count as 0 s.
        let a_route = e.samples.iter().filter(|s| s.label("route") == Some("/a"));
        let les: Vec<String> = a_route.filter_map(|s| s.label("le").map(Into::into)).collect();
        let want: Vec<String> = BUCKETS.iter().map(f64::to_string).chain(["+Inf".into()]).collect();
        assert_eq!(les, want);
        let a = |le: &str| e.sum("swoop_request_duration_seconds_bucket", &[("route", "/a"), ("le", le)]);
        assert_eq!((a("0.0005"), a("5"), a("10"), a("+Inf")), (2.0, 2.0, 3.0, 3.0));
        assert_eq!(e.sum("swoop_request_duration_seconds_sum", &[("route", "/a")]), 7.0);
        let lookup = |le: &str| {
            let labels = [("route", "/swoop.v1.LibraryService/Lookup"), ("le", le)];
            e.sum("swoop_request_duration_seconds_bucket", &labels)
        };
        assert_eq!((lookup("0.01"), lookup("0.025"), lookup("+Inf")), (0.0, 1.0, 2.0));

        assert_eq!(e.sum("swoop_lookups_total", &[("result", "confident")]), 6.0);
        assert_eq!(e.sum("swoop_lookups_total", &[("result", "not_confident")]), 2.0);
        assert_eq!(
            e.sum("swoop_jobs", &[("state", "running")]),
            2.0,
            "a state given twice is summed"
        );
        assert_eq!(
            (e.sum("swoop_jobs", &[("state", "done")]), e.count("swoop_jobs")),
            (4.0, 2)
        );
        assert_eq!(e.sum("swoop_library_primitives", &[]), 40.0);
        assert_eq!(e.sum("swoop_index_maneuvers", &[]), 3.0);
    }

    #[test]
    fn denied_requests_count_by_transport_and_reason() {
        use DeniedReason::*;
        let all = DeniedReason::ALL;
        let m = Metrics::new();
        for reason in all {
            assert!(reason.as_str().bytes().all(|b| b.is_ascii_lowercase() || b == b'_'));
            assert_eq!(DeniedReason::parse(reason.as_str()), Some(reason));
            m.observe_denied("http", reason);
        }
        m.observe_denied("http", Unauthenticated);
        m.observe_denied("grpc", Unauthenticated);
        let e = parse(&m.render(&Gauges::default())).unwrap();
        let denied = |t: &str, r: &str| e.sum("swoop_requests_denied_total", &[("transport", t), ("reason", r)]);
        assert_eq!(
            e.count("swoop_requests_denied_total"),
            all.len() + 1,
            "distinct reasons"
        );
        assert_eq!(denied("http", "unauthenticated"), 2.0);
        assert_eq!(denied("grpc", "unauthenticated"), 1.0);
        assert_eq!(denied("http", "unsupported_media_type"), 1.0);
        assert_eq!(e.count("swoop_requests_total"), 0, "a denial is not a finished request");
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
                        m.observe_denied("grpc", DeniedReason::Overloaded);
                    }
                })
            })
            .collect();
        for t in threads {
            t.join().unwrap();
        }
        let e = parse(&m.render(&Gauges::default())).unwrap();
        assert_eq!(e.sum("swoop_requests_total", &[]), 2000.0);
        assert_eq!(e.sum("swoop_request_duration_seconds_count", &[]), 2000.0);
        assert_eq!(e.sum("swoop_lookups_total", &[]), 4000.0);
        assert_eq!(
            e.sum("swoop_requests_denied_total", &[("reason", "overloaded")]),
            2000.0
        );
    }

    #[test]
    fn metrics_are_shareable() {
        fn send_sync<T: Send + Sync + 'static>() {}
        send_sync::<Metrics>();
        send_sync::<MetricsLayer>();
    }
}
