//! The real `swoop` binary against a real swoop server, started in this
//! test process through the server's library API (a temporary SQLite file,
//! ephemeral ports) and reached over gRPC like any remote server.

mod support;

use std::process::Command;
use support::{assert_one_line_error, dead_url, json, stderr, swoop, TestServer};

#[test]
fn an_empty_server_has_stats_and_no_maneuvers() {
    let server = TestServer::start();
    let url = server.url.as_str();
    let v = json(&swoop(&["library", "stats", "--server", url, "--json"]));
    assert_eq!(v["maneuvers"], 0);
    assert_eq!(v["primitives"], 0);
    assert!(v["entry_speed_mps"]["min"].is_null());
    let out = swoop(&["library", "ls", "--server", url]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(String::from_utf8_lossy(&out.stdout).trim(), "0 maneuvers");
    assert_one_line_error(
        &swoop(&["library", "show", "999999", "--server", url]),
        "maneuver 999999 not found",
    );
    // The environment names the server when --server does not.
    let out = Command::new(env!("CARGO_BIN_EXE_swoop"))
        .args(["library", "stats"])
        .env("SWOOP_SERVER", url)
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stdout).contains(&format!("library at {url}")));
}

#[test]
fn train_list_show_export_import_fly_and_compare_through_a_server() {
    let server = TestServer::start();
    let url = server.url.as_str();
    let dir = tempfile::tempdir().unwrap();
    let exported = dir.path().join("trained.json");
    let v = json(&swoop(&[
        "train",
        "--course",
        "lab",
        "--iterations",
        "10",
        "--server",
        url,
        "--library",
        exported.to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(v["state"], "succeeded");
    let job_id = v["job_id"].as_i64().unwrap();
    let maneuvers = v["maneuvers"].as_u64().unwrap();
    assert!(maneuvers >= 3, "{v}");
    assert_eq!(v["episodes"].as_u64().unwrap(), maneuvers * 10);
    for key in ["primitives", "positive_q_maneuvers", "wall_time_s", "passes", "seed"] {
        assert!(v.get(key).is_some(), "train summary lacks {key}: {v}");
    }
    assert!(std::fs::read_to_string(&exported)
        .unwrap()
        .contains("\"swoop-library\""));

    // ls: everything, by job, a limit, a filter nothing matches.
    let v = json(&swoop(&["library", "ls", "--server", url, "--json"]));
    let listed = v["maneuvers"].as_array().unwrap();
    assert_eq!(listed.len() as u64, maneuvers);
    assert_eq!(listed[0]["job_id"], job_id);
    let v = json(&swoop(&[
        "library",
        "ls",
        "--server",
        url,
        "--job",
        &job_id.to_string(),
        "--limit",
        "2",
        "--json",
    ]));
    assert_eq!(v["maneuvers"].as_array().unwrap().len(), 2);
    assert_eq!(v["truncated"], true);
    let v = json(&swoop(&[
        "library",
        "ls",
        "--server",
        url,
        "--min-speed",
        "100",
        "--json",
    ]));
    assert!(v["maneuvers"].as_array().unwrap().is_empty());
    let out = swoop(&["library", "ls", "--server", url]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.starts_with("id  label"), "{text}");
    assert!(text.contains("lab turn 0"), "{text}");

    // show: the state and the primitives explored for it.
    let id = listed[0]["id"].as_i64().unwrap().to_string();
    let v = json(&swoop(&["library", "show", &id, "--server", url, "--json"]));
    assert_eq!(v["shape_m"].as_array().unwrap().len(), 5);
    let primitives = v["primitives"].as_array().unwrap();
    assert_eq!(primitives.len() as u64, v["primitive_count"].as_u64().unwrap());
    assert!(primitives[0]["duration_s"].as_f64().unwrap() > 0.0);
    let out = swoop(&["library", "show", &id, "--server", url]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("yaw_rate_radps"));

    // export → import --replace → export: the same bytes.
    let a = dir.path().join("a.json");
    let b = dir.path().join("b.json");
    let v = json(&swoop(&[
        "library",
        "export",
        a.to_str().unwrap(),
        "--server",
        url,
        "--json",
    ]));
    assert_eq!(v["maneuvers"].as_u64().unwrap(), maneuvers);
    let v = json(&swoop(&[
        "library",
        "import",
        a.to_str().unwrap(),
        "--replace",
        "--server",
        url,
        "--json",
    ]));
    assert_eq!(v["maneuvers"].as_u64().unwrap(), maneuvers);
    assert_eq!(v["maneuver_ids"].as_array().unwrap().len() as u64, maneuvers);
    json(&swoop(&[
        "library",
        "export",
        b.to_str().unwrap(),
        "--server",
        url,
        "--json",
    ]));
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&exported).unwrap());
    // A file that is not a library is refused by the server with core's message.
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, "{\"format\": 1}").unwrap();
    assert_one_line_error(
        &swoop(&["library", "import", bad.to_str().unwrap(), "--server", url]),
        "malformed library",
    );

    // The agent asks the server at each turn.
    let v = json(&swoop(&[
        "fly",
        "--course",
        "lab",
        "--controller",
        "agent",
        "--server",
        url,
        "--json",
    ]));
    assert_eq!(v["controller"], "agent");
    assert_eq!(v["completed"], true);
    for t in v["turns"].as_array().unwrap() {
        assert!(t["confident"].is_boolean(), "{t}");
        // A veto may only be the agent's own rollout, never a failed lookup.
        let veto = t["decision"]["veto"].as_str();
        assert!(veto.is_none_or(|v| v.starts_with("rollout ")), "a lookup failed: {t}");
        // The nearest stored state comes back even when not confident.
        assert!(t["decision"]["maneuver_label"].is_string(), "{t}");
    }

    let v = json(&swoop(&[
        "compare", "--course", "lab", "--server", url, "--seeds", "1", "--json",
    ]));
    for key in [
        "course",
        "speed_scale",
        "baseline",
        "agent",
        "improvement_pct",
        "turns",
        "seeds",
        "baseline_over_seeds",
        "agent_over_seeds",
    ] {
        assert!(v.get(key).is_some(), "compare lacks {key}");
    }
    assert_eq!(v["seeds"].as_array().unwrap().len(), 1);
    for key in [
        "index",
        "confident",
        "authority",
        "baseline_time_s",
        "agent_time_s",
        "improvement_pct",
    ] {
        assert!(v["turns"][0].get(key).is_some(), "compare turn lacks {key}");
    }

    // An explicit --library beats SWOOP_SERVER (here a dead one).
    let out = Command::new(env!("CARGO_BIN_EXE_swoop"))
        .args(["fly", "--course", "lab", "--controller", "agent", "--library"])
        .arg(&exported)
        .env("SWOOP_SERVER", dead_url())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
}

#[test]
fn an_unreachable_server_is_a_one_line_error_naming_it() {
    let url = dead_url();
    let url = url.as_str();
    let cases: Vec<Vec<&str>> = vec![
        vec!["library", "stats", "--server", url],
        vec!["library", "ls", "--server", url, "--json"],
        vec!["train", "--course", "lab", "--iterations", "10", "--server", url],
        vec!["fly", "--course", "lab", "--controller", "agent", "--server", url],
        vec!["compare", "--course", "lab", "--server", url, "--json"],
    ];
    for args in cases {
        let out = swoop(&args);
        assert_one_line_error(&out, &format!("cannot reach the swoop server at {url}"));
        assert!(
            out.stdout.is_empty(),
            "{args:?} printed {:?}",
            String::from_utf8_lossy(&out.stdout)
        );
    }
    assert_one_line_error(&swoop(&["library", "stats", "--server", "http://"]), "--server");
}

#[test]
fn bad_remote_arguments_are_refused() {
    let out = swoop(&[
        "compare",
        "--course",
        "lab",
        "--library",
        "x.json",
        "--server",
        "http://h:1",
    ]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("cannot be used with"), "{}", stderr(&out));
    assert_one_line_error(
        &swoop(&["compare", "--course", "lab"]),
        "needs --library FILE or --server URL",
    );
    assert_one_line_error(&swoop(&["train", "--course", "lab"]), "train needs --library FILE");
    assert_one_line_error(
        &swoop(&["train", "--course", "lab", "--server", "http://h:1", "--threads", "2"]),
        "--threads",
    );
    assert_one_line_error(
        &swoop(&[
            "train",
            "--course",
            "lab",
            "--server",
            "http://h:1",
            "--primitive-feedback",
            "off",
        ]),
        "--primitive-feedback applies to training here",
    );
    let server = TestServer::start();
    assert_one_line_error(
        &swoop(&["train", "--course", "nowhere", "--server", &server.url]),
        "refused the request",
    );
}

#[test]
fn a_canceled_job_is_a_failure_with_a_clear_message() {
    use swoop_proto::v1 as pb;
    use swoop_proto::v1::training_service_client::TrainingServiceClient;
    let server = TestServer::start();
    let url = server.url.clone();
    let mut client = server
        .runtime
        .block_on(TrainingServiceClient::connect(url.clone()))
        .unwrap();
    let job = |client: &mut TrainingServiceClient<_>, spec| {
        server
            .runtime
            .block_on(client.submit_job(pb::SubmitJobRequest { spec: Some(spec) }))
            .unwrap()
            .into_inner()
    };
    // A long job keeps the only worker busy, so the CLI's job stays queued.
    let blocker = job(
        &mut client,
        pb::JobSpec {
            target: Some(pb::job_spec::Target::Catalog("standard".into())),
            iterations: Some(500),
            ..Default::default()
        },
    );
    let child = Command::new(env!("CARGO_BIN_EXE_swoop"))
        .args(["train", "--course", "lab", "--iterations", "10", "--server", &url])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Wait for the CLI's job to exist, then cancel it.
    let queued = blocker.id + 1;
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
    while server
        .runtime
        .block_on(client.get_job(pb::GetJobRequest { id: queued }))
        .is_err()
    {
        assert!(std::time::Instant::now() < deadline, "the CLI never submitted");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    for id in [queued, blocker.id] {
        server
            .runtime
            .block_on(client.cancel_job(pb::CancelJobRequest { id }))
            .unwrap();
    }
    let out = child.wait_with_output().unwrap();
    assert!(!out.status.success());
    let err = stderr(&out);
    assert!(
        err.contains(&format!("swoop: job {queued} submitted to {url}")),
        "{err}"
    );
    assert!(
        err.contains(&format!("swoop: error: job {queued} was canceled")),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

#[cfg(feature = "demo")]
#[test]
fn demo_trains_on_an_in_process_server_and_compares() {
    let plots = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_swoop"))
        .args(["demo", "--iterations", "10", "--passes", "1", "--seeds", "1", "--plot"])
        .arg(plots.path())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}{}", text, stderr(&out));
    for needle in [
        "starting a swoop server in-process",
        "gRPC on http://127.0.0.1:",
        "training job 1 submitted",
        "job 1 succeeded",
        "maze at speed scale",
        "turn  confident  authority",
        "over seeds 1..=1",
        "the two flights drawn",
        "shutting the server down",
    ] {
        assert!(text.contains(needle), "{needle:?} not in:\n{text}");
    }
    assert!(plots.path().join("maze-compare.svg").exists());
    // Its temporary database is gone.
    let db = text
        .split("database sqlite://")
        .nth(1)
        .and_then(|rest| rest.split(')').next())
        .unwrap();
    assert!(!std::path::Path::new(db).exists(), "{db} left behind");

    let out = Command::new(env!("CARGO_BIN_EXE_swoop"))
        .args([
            "demo",
            "--course",
            "lab",
            "--iterations",
            "10",
            "--passes",
            "1",
            "--json",
            "--plot",
        ])
        .arg(plots.path())
        .output()
        .unwrap();
    let v = json(&out);
    assert_eq!(v["course"], "lab");
    assert_eq!(
        v["plot"].as_str().map(std::path::PathBuf::from),
        Some(plots.path().join("lab-compare.svg"))
    );
    assert!(v["server"]["grpc"].as_str().unwrap().starts_with("http://127.0.0.1:"));
    assert!(v["server"]["http"].as_str().unwrap().starts_with("http://127.0.0.1:"));
    assert_eq!(v["job"]["state"], "succeeded");
    assert_eq!(v["job"]["maneuvers"], 3);
    for key in ["baseline", "agent", "turns", "improvement_pct"] {
        assert!(v.get(key).is_some(), "demo JSON lacks {key}");
    }
}
