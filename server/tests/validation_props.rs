//! Property tests of input validation: whatever a client sends (NaN, ±inf,
//! huge, negative, empty, very long), the `app::input` parsers, the inline
//! world check and the core file loaders answer Ok with finite values or an
//! error naming a field — they never panic. Messages and exact bounds are
//! not asserted, so the bounds may tighten without breaking these.

use proptest::prelude::*;
use swoop_core::course::{Course, BUILTIN};
use swoop_core::library::Library;
use swoop_core::maneuver::SHAPE_POINTS;
use swoop_server::app::input::{
    self, BoxInput, ClosureInput, JobSpecInput, RangeInput, StateInput, WorldInput, MAX_PAGE_SIZE,
};
use swoop_server::app::{world_course, AppError, AppResult};

/// Floats a hostile client would send, plus ordinary ones.
fn hostile_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(f64::MAX),
        Just(f64::MIN),
        Just(f64::MIN_POSITIVE),
        Just(-0.0),
        Just(0.0),
        any::<f64>(),
        -1e3..1e3f64,
    ]
}

fn point() -> impl Strategy<Value = [f64; 3]> {
    [hostile_f64(), hostile_f64(), hostile_f64()]
}

/// Any text, including long runs and the empty string.
fn hostile_text() -> impl Strategy<Value = String> {
    prop_oneof![
        Just(String::new()),
        ".{0,40}",
        "[0-9-]{0,30}",
        (any::<char>(), 1000..5000usize).prop_map(|(c, n)| c.to_string().repeat(n)),
    ]
}

/// The error is a rejection of the input that names a field under `prefix`.
fn names_field<T>(r: &AppResult<T>, prefix: &str) -> bool {
    match r {
        Ok(_) => true,
        Err(AppError::InvalidArgument { field, .. }) => field.starts_with(prefix),
        Err(_) => false,
    }
}

fn state_input() -> impl Strategy<Value = StateInput> {
    (hostile_f64(), prop::collection::vec(point(), 0..=SHAPE_POINTS + 2)).prop_map(|(entry_speed_mps, shape_m)| {
        StateInput {
            entry_speed_mps,
            shape_m,
        }
    })
}

fn box_input() -> impl Strategy<Value = BoxInput> {
    (point(), point()).prop_map(|(min_m, max_m)| BoxInput { min_m, max_m })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn states(s in state_input()) {
        let r = s.parse("state");
        prop_assert!(names_field(&r, "state"), "{r:?}");
        if let Ok(st) = r {
            prop_assert!(st.is_finite() && st.entry_speed_mps >= 0.0);
            prop_assert_eq!(s.shape_m.len(), SHAPE_POINTS);
        }
    }

    #[test]
    fn closures(
        u in prop::option::of(hostile_f64()),
        l in prop::option::of(hostile_f64()),
        samples in prop::option::of(any::<u32>()),
        speedup in prop::option::of(any::<bool>()),
    ) {
        let c = ClosureInput { epsilon_u_mps: u, epsilon_lambda_m: l, samples, require_speedup: speedup };
        let r = ClosureInput::parse(Some(&c), "closure");
        prop_assert!(names_field(&r, "closure"), "{r:?}");
        if let Ok(c) = r {
            prop_assert!(c.epsilon_u_mps.is_finite() && c.epsilon_u_mps >= 0.0);
            prop_assert!(c.epsilon_lambda_m.is_finite() && c.epsilon_lambda_m >= 0.0);
            prop_assert!(c.samples >= 2);
        }
    }

    #[test]
    fn ranges(min in prop::option::of(hostile_f64()), max in prop::option::of(hostile_f64())) {
        let r = RangeInput { min, max }.parse("q");
        prop_assert!(names_field(&r, "q"), "{r:?}");
        if let Ok(r) = r {
            prop_assert!(r.min.is_none_or(f64::is_finite) && r.max.is_none_or(f64::is_finite));
            if let (Some(lo), Some(hi)) = (r.min, r.max) {
                prop_assert!(lo <= hi);
            }
        }
    }

    #[test]
    fn pages_ids_and_numbers(size in any::<u32>(), token in hostile_text(), raw in any::<i64>(), v in hostile_f64(), p in point()) {
        let r = input::page(size, &token);
        prop_assert!(names_field(&r, "page_"), "{r:?}");
        if let Ok((size, after)) = r {
            prop_assert!((1..=MAX_PAGE_SIZE).contains(&size));
            prop_assert!(after.is_none_or(|a| a > 0));
        }
        let r = input::id("id", raw);
        prop_assert!(names_field(&r, "id"));
        prop_assert!(r.is_ok_and(|i| i > 0) || raw <= 0);
        let r = input::finite("reward", v);
        prop_assert!(names_field(&r, "reward") && r.is_ok() == v.is_finite());
        let r = input::vec3("start_m", p);
        let in_bounds = p.iter().all(|c| c.is_finite() && c.abs() <= input::MAX_COORDINATE_M);
        prop_assert!(names_field(&r, "start_m.") && r.is_ok() == in_bounds, "{r:?}");
    }

    #[test]
    fn job_specs(
        course in prop::option::of(prop_oneof![Just("maze".to_owned()), Just("lab".to_owned()), hostile_text()]),
        catalog in prop::option::of(prop_oneof![Just("standard".to_owned()), hostile_text()]),
        iterations in prop::option::of(any::<u32>()),
        epsilon in prop::option::of(hostile_f64()),
        seed in prop::option::of(any::<u64>()),
        passes in prop::option::of(any::<u32>()),
    ) {
        let spec = JobSpecInput { course, catalog, iterations, epsilon, seed, passes };
        let r = spec.parse("spec");
        prop_assert!(names_field(&r, "spec"), "{r:?}");
        if let Ok(s) = r {
            prop_assert!(s.epsilon.is_finite() && s.iterations >= 1 && s.passes >= 1);
        }
    }

    #[test]
    fn inline_worlds(
        bounds in prop::option::of(box_input()),
        obstacles in prop::collection::vec(box_input(), 0..4),
        gates_m in prop::collection::vec(point(), 0..4),
        grid_resolution_m in prop::option::of(hostile_f64()),
        start in point(),
        goal in point(),
    ) {
        let (Ok(start), Ok(goal)) = (input::vec3("start_m", start), input::vec3("goal_m", goal)) else {
            return Ok(());
        };
        let world = WorldInput { bounds, obstacles, gates_m, grid_resolution_m };
        let r = world_course(&world, start, goal);
        prop_assert!(names_field(&r, "obstacles"), "{r:?}");
        if let Ok(c) = r {
            prop_assert!(c.bounds.is_valid() && c.grid_resolution_m.is_finite());
        }
    }

    #[test]
    fn library_files_never_panic(text in hostile_text()) {
        let _ = Library::from_json(&text, "prop");
    }

    #[test]
    fn library_files_with_hostile_numbers(
        numbers in prop::collection::vec(
            prop_oneof![
                hostile_f64().prop_map(|v| v.to_string()),
                Just("1e400".to_owned()),
                Just("-1".to_owned()),
                Just("18446744073709551616".to_owned()),
                Just("null".to_owned()),
                Just("[]".to_owned()),
            ],
            26,
        ),
        primitives in 0..3usize,
    ) {
        // A well-formed file whose every number is replaced by a hostile one.
        let n = |i: usize| numbers[i].as_str();
        let shape: Vec<String> = (0..5).map(|i| format!("[{},{},{}]", n(1 + 3 * i), n(2 + 3 * i), n(3 + 3 * i))).collect();
        let action = format!(
            r#"{{"primitive":{{"duration_s":{},"roll_rad":[{},{}],"pitch_rad":[{},{},{}],"yaw_rate_radps":[{},{}]}},"q":{},"visits":{}}}"#,
            n(16), n(17), n(18), n(19), n(20), n(21), n(22), n(23), n(24), n(25)
        );
        let actions = vec![action; primitives].join(",");
        let text = format!(
            r#"{{"format":"swoop-library","version":1,"maneuvers":[{{"label":"m","state":{{"entry_speed_mps":{},"shape_m":[{}]}},"nominal_duration_s":{},"actions":[{actions}]}}]}}"#,
            n(0), shape.join(","), n(16)
        );
        if let Ok(lib) = Library::from_json(&text, "prop") {
            prop_assert!(lib.maneuvers.iter().all(|m| m.state.is_finite()));
        }
    }

    #[test]
    fn course_files_never_panic(text in hostile_text()) {
        let _ = Course::parse(&text, "prop");
    }

    #[test]
    fn course_files_with_a_hostile_value(
        course in 0..BUILTIN.len(),
        pick in any::<prop::sample::Index>(),
        value in prop_oneof![
            hostile_f64().prop_map(|v| format!("{v:?}")),
            Just("nan".to_owned()),
            Just("-inf".to_owned()),
            Just("1e400".to_owned()),
            Just("\"x\"".to_owned()),
            Just("[]".to_owned()),
            Just(String::new()),
        ],
    ) {
        // A shipped course with one of its numbers replaced.
        let text = BUILTIN[course].1;
        let numbers: Vec<(usize, usize)> = number_spans(text);
        let (start, end) = numbers[pick.index(numbers.len())];
        let edited = format!("{}{value}{}", &text[..start], &text[end..]);
        if let Ok(c) = Course::parse(&edited, "prop") {
            prop_assert!(c.bounds.is_valid() && c.grid_resolution_m.is_finite());
            prop_assert!(c.start.iter().chain(c.goal.iter()).all(|v| v.is_finite()));
        }
    }
}

/// Byte spans of the numeric literals of a TOML text outside comments and strings.
fn number_spans(text: &str) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        let code = line.split('#').next().unwrap_or("");
        if let Some(eq) = code.find('=').filter(|_| !code.contains('"')) {
            let bytes = code.as_bytes();
            let mut i = eq;
            while i < bytes.len() {
                if bytes[i].is_ascii_digit() || bytes[i] == b'-' {
                    let start = i;
                    while i < bytes.len() && (bytes[i].is_ascii_digit() || b".-+eE_".contains(&bytes[i])) {
                        i += 1;
                    }
                    spans.push((offset + start, offset + i));
                } else {
                    i += 1;
                }
            }
        }
        offset += line.len();
    }
    assert!(!spans.is_empty(), "a shipped course has numbers");
    spans
}
