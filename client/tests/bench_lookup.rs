//! `swoop bench lookup` against a real swoop server started in this test
//! process (a temporary SQLite file, ephemeral ports) holding a small
//! synthetic library imported over gRPC. The counts must add up and the
//! percentiles be ordered; wall-clock values are never asserted.

mod support;

use std::path::Path;
use std::process::Output;
use support::{json, stderr, swoop, TestServer};
use swoop_core::library::{Closure, Library};
use swoop_core::synth::{turn_families, Distribution, Synth, SynthSpec};
use swoop_core::vehicle::Vehicle;

/// A few hundred clustered maneuvers, as `swoop library synth --seed 0` draws them.
fn synthetic_library(maneuvers: usize) -> Library {
    let families = turn_families(&Vehicle::fpv250()).unwrap();
    let spec = SynthSpec {
        maneuvers,
        distribution: Distribution::Clustered,
        seed: 0,
        actions_per_maneuver: None,
        closure: Closure::default(),
    };
    Library {
        maneuvers: Synth::new(spec, &families).unwrap().collect(),
    }
}

/// A failure with one line on stderr that contains `needle`, and no panic.
fn assert_refused(out: &Output, needle: &str) {
    let err = stderr(out);
    assert!(!out.status.success(), "succeeded, stderr: {err}");
    assert!(err.contains(needle), "{needle:?} not in: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
}

/// The report's invariants: every request is ok or an error of some kind,
/// some were ok, and the latency percentiles are ordered.
fn assert_report(v: &serde_json::Value, mode: &str, requests: u64, server: &str) {
    assert_eq!(v["mode"], mode, "{v}");
    assert_eq!(v["server"], server, "{v}");
    assert_eq!(v["requests"].as_u64(), Some(requests), "{v}");
    let ok = v["ok"].as_u64().unwrap();
    let errors: u64 = v["errors"]
        .as_object()
        .unwrap()
        .values()
        .map(|n| n.as_u64().unwrap())
        .sum();
    assert_eq!(ok + errors, requests, "{v}");
    assert!(ok > 0, "{v}");
    assert!(v["confident"].as_u64().unwrap() <= ok, "{v}");
    assert!(v["duration_s"].as_f64().unwrap() > 0.0, "{v}");
    assert!(v["achieved_rate_per_s"].as_f64().unwrap() > 0.0, "{v}");
    let l = &v["latency_ms"];
    let at = |k: &str| l[k].as_f64().unwrap_or_else(|| panic!("latency_ms.{k} missing: {v}"));
    let ordered = [at("p50"), at("p90"), at("p99"), at("p999"), at("max")];
    assert!(ordered[0] >= 0.0, "{v}");
    assert!(ordered.windows(2).all(|w| w[0] <= w[1]), "{v}");
}

#[test]
fn every_mode_counts_its_lookups_against_a_live_server() {
    let server = TestServer::start();
    let url = server.url.as_str();
    let library = synthetic_library(300);
    assert!(server.import(&library) > 0);

    let v = json(&swoop(&[
        "bench",
        "lookup",
        "--server",
        url,
        "--sequential",
        "50",
        "--json",
    ]));
    assert_report(&v, "sequential", 50, url);
    assert_eq!(v["connections"], 1);
    // The synthetic states of seed 0 are the imported library's own: ε-close.
    assert!(v["confident"].as_u64().unwrap() > 0, "{v}");

    let v = json(&swoop(&[
        "bench",
        "lookup",
        "--server",
        url,
        "--concurrency",
        "4",
        "--requests",
        "200",
        "--json",
    ]));
    assert_report(&v, "closed_loop", 200, url);
    assert_eq!(v["concurrency"], 4);

    let v = json(&swoop(&[
        "bench",
        "lookup",
        "--server",
        url,
        "--rate",
        "200",
        "--duration",
        "1",
        "--json",
    ]));
    assert_report(&v, "open_loop", 200, url);
    assert_eq!(v["target_rate_per_s"], 200.0);
    assert_eq!(v["connections"], 4);
    assert!(v["send_lag_ms"]["max"].is_number(), "{v}");

    // The states of a library file, shuffled, with alternatives; as text.
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("states.json");
    library.save(&file).unwrap();
    let out = swoop(&[
        "bench",
        "lookup",
        "--server",
        url,
        "--sequential",
        "20",
        "--states",
        file.to_str().unwrap(),
        "--shuffle",
        "--alternatives",
        "2",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    for line in [
        "requests       20 sent, 20 ok",
        "latency (ms)   p50 ",
        "errors         none",
        "300 states, shuffled",
    ] {
        assert!(text.contains(line), "{line:?} not in:\n{text}");
    }
}

#[test]
fn bad_arguments_are_refused_naming_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty.json");
    Library::default().save(&empty).unwrap();
    let missing = dir.path().join("missing.json");
    let (empty, missing) = (path(&empty), path(&missing));
    let cases: [(&[&str], &str); 9] = [
        (&["--rate", "0", "--duration", "1"], "--rate"),
        (&["--rate", "-5", "--duration", "1"], "--rate"),
        (&["--rate", "10", "--duration", "0"], "--duration"),
        (&["--rate", "10"], "--duration"),
        (&["--concurrency", "0", "--requests", "10"], "--concurrency"),
        (&["--concurrency", "2", "--requests", "0"], "--requests"),
        (&["--sequential", "5", "--rate", "1", "--duration", "1"], "--sequential"),
        (&["--sequential", "5", "--states", &missing], "--states"),
        (&["--sequential", "5", "--states", &empty], "--states"),
    ];
    for (flags, needle) in cases {
        // No server listens there: the arguments must fail before any connection.
        let mut args = vec!["bench", "lookup", "--server", "http://127.0.0.1:9"];
        args.extend_from_slice(flags);
        assert_refused(&swoop(&args), needle);
    }
    assert_refused(&swoop(&["bench", "lookup"]), "--rate");
}

fn path(p: &Path) -> String {
    p.to_str().unwrap().to_string()
}

#[test]
fn an_unreachable_server_is_an_error_naming_it() {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let url = format!("http://127.0.0.1:{}", listener.local_addr().unwrap().port());
    drop(listener);
    for mode in [&["--sequential", "5"][..], &["--rate", "10", "--duration", "1"]] {
        let mut args = vec!["bench", "lookup", "--server", url.as_str()];
        args.extend_from_slice(mode);
        let out = swoop(&args);
        assert_refused(&out, &url);
        assert!(stderr(&out).starts_with("swoop: error: "), "{}", stderr(&out));
    }
}
