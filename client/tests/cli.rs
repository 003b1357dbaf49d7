//! The real `swoop` binary, run as a user would.

use std::process::Command;

fn swoop(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_swoop"))
        .args(args)
        // A user's SWOOP_SERVER would turn local runs into remote ones.
        .env_remove("SWOOP_SERVER")
        .output()
        .expect("run swoop")
}

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn fly_json_has_the_documented_fields() {
    let out = swoop(&["fly", "--course", "lab", "--controller", "baseline", "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "course",
        "controller",
        "completed",
        "crashed",
        "crash_reason",
        "navigation_time_s",
        "max_speed_mps",
        "mean_deviation_m",
        "max_deviation_m",
        "speed_scale",
        "turns",
    ] {
        assert!(v.get(key).is_some(), "missing {key} in {v}");
    }
    assert_eq!(v["course"], "lab");
    assert_eq!(v["controller"], "baseline");
    assert_eq!(v["completed"], true);
    let turns = v["turns"].as_array().unwrap();
    assert!(!turns.is_empty());
    for key in [
        "index",
        "entry_time_s",
        "execution_time_s",
        "turn_angle_deg",
        "altitude_change_m",
    ] {
        assert!(turns[0].get(key).is_some(), "turn lacks {key}");
    }
}

#[test]
fn fly_summary_is_readable_and_trace_is_a_csv() {
    let dir = std::env::temp_dir().join(format!("swoop-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let trace = dir.join("lab.csv");
    let out = swoop(&[
        "fly",
        "--course",
        "lab",
        "--seed",
        "3",
        "--speed-scale",
        "2",
        "--trace",
        trace.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("lab · baseline · speed scale 2.000 · disturbance seed 3"),
        "{text}"
    );
    assert!(text.contains("completed in"), "{text}");
    let csv = std::fs::read_to_string(&trace).unwrap();
    let mut lines = csv.lines();
    let header = lines.next().unwrap();
    assert!(header.starts_with("t_s,x_m,y_m,z_m,vx_mps,vy_mps,vz_mps,qw,qx,qy,qz,wx_radps,wy_radps,wz_radps,"));
    assert!(header.contains("w1_cmd_radps,w2_cmd_radps,w3_cmd_radps,w4_cmd_radps,w1_radps,w2_radps,w3_radps,w4_radps"));
    assert!(header.contains("x_ref_m,y_ref_m,z_ref_m,authority"));
    let columns = header.split(',').count();
    let rows: Vec<&str> = lines.collect();
    assert!(rows.len() > 1000);
    assert!(rows.iter().all(|r| r.split(',').count() == columns));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_input_is_one_line_and_a_non_zero_exit() {
    let malformed = std::env::temp_dir().join(format!("swoop-bad-{}.toml", std::process::id()));
    std::fs::write(&malformed, "name = \"x\"\nstart = [0, 0]\n").unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["fly", "--course", "nowhere"], "unknown course `nowhere`"),
        (
            vec!["fly", "--course", malformed.to_str().unwrap()],
            "malformed course file",
        ),
        (vec!["fly", "--course", "maze", "--speed-scale", "-1"], "--speed-scale"),
        (vec!["fly", "--course", "maze", "--speed-scale", "fast"], "not a number"),
        (vec!["fly", "--course", "maze", "--controller", "pilot"], "--controller"),
        (
            vec!["fly", "--course", "maze", "--primitive-feedback", "maybe"],
            "--primitive-feedback",
        ),
        (
            vec![
                "train",
                "--course",
                "lab",
                "--library",
                "x.json",
                "--primitive-feedback",
                "1",
            ],
            "--primitive-feedback",
        ),
        (
            vec!["fly", "--course", "lab", "--trace", "/nonexistent/dir/t.csv"],
            "cannot create trace file",
        ),
        (
            vec!["fly", "--course", "lab", "--vehicle", "/nonexistent.toml"],
            "cannot read vehicle file",
        ),
    ];
    for (args, needle) in cases {
        let out = swoop(&args);
        assert!(!out.status.success(), "{args:?} succeeded");
        let err = stderr(&out);
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
    std::fs::remove_file(&malformed).ok();
}

#[test]
fn tune_finds_the_stored_limit() {
    let out = swoop(&["tune", "--course", "lab", "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let found = v["speed_scale"].as_f64().unwrap();
    let stored = swoop_core::course::Course::load("lab")
        .unwrap()
        .baseline
        .unwrap()
        .speed_scale;
    assert_eq!(
        found, stored,
        "courses/lab.toml is stale: run swoop tune --course lab --write"
    );
    assert!(v["first_failure_scale"].as_f64().unwrap() > found);
}

#[test]
fn train_fly_agent_and_compare_work_together() {
    let dir = std::env::temp_dir().join(format!("swoop-train-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let lib = dir.join("lab.json");
    let lib_s = lib.to_str().unwrap();
    let out = swoop(&[
        "train",
        "--course",
        "lab",
        "--library",
        lib_s,
        "--iterations",
        "20",
        "--seed",
        "4",
        "--passes",
        "1",
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["maneuvers"], 3);
    assert_eq!(v["episodes"], 60);
    for key in ["positive_q_maneuvers", "wall_time_s", "primitives"] {
        assert!(v.get(key).is_some(), "train summary lacks {key}");
    }
    assert_eq!(v["primitive_feedback"], true, "feedback is the default");
    let file: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&lib).unwrap()).unwrap();
    assert_eq!(file["format"], "swoop-library");

    let out = swoop(&[
        "fly",
        "--course",
        "lab",
        "--controller",
        "agent",
        "--library",
        lib_s,
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["controller"], "agent");
    for t in v["turns"].as_array().unwrap() {
        assert!(t["confident"].is_boolean() && t["authority"].is_string(), "{t}");
    }

    let out = swoop(&[
        "compare",
        "--course",
        "lab",
        "--library",
        lib_s,
        "--seeds",
        "2",
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in ["course", "baseline", "agent", "improvement_pct", "turns", "seeds"] {
        assert!(v.get(key).is_some(), "compare lacks {key}");
    }
    assert_eq!(v["seeds"].as_array().unwrap().len(), 2);
    let turn = &v["turns"][0];
    for key in [
        "index",
        "confident",
        "baseline_time_s",
        "agent_time_s",
        "improvement_pct",
    ] {
        assert!(turn.get(key).is_some(), "compare turn lacks {key}");
    }

    // Bad input: agent without a library, a missing library, a malformed one.
    let out = swoop(&["fly", "--course", "lab", "--controller", "agent"]);
    assert!(
        !out.status.success() && stderr(&out).contains("--library"),
        "{}",
        stderr(&out)
    );
    let out = swoop(&["compare", "--course", "lab", "--library", "/nonexistent.json"]);
    assert!(
        !out.status.success() && stderr(&out).contains("cannot read library"),
        "{}",
        stderr(&out)
    );
    std::fs::write(dir.join("bad.json"), "{\"format\": 1}").unwrap();
    let out = swoop(&[
        "compare",
        "--course",
        "lab",
        "--library",
        dir.join("bad.json").to_str().unwrap(),
    ]);
    assert!(
        !out.status.success() && stderr(&out).contains("malformed library"),
        "{}",
        stderr(&out)
    );
    assert_eq!(stderr(&out).trim_end().lines().count(), 1);
    let out = swoop(&["train", "--library", lib_s]);
    assert!(!out.status.success(), "train without a training set");
    std::fs::remove_dir_all(&dir).ok();
}
