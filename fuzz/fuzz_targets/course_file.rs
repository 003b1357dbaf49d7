//! Any bytes as a course file: the TOML parser and its validation must
//! answer Ok or Err, never panic; a course it accepts must survive its own
//! round trip, which the planner relies on when it rewrites a course.
#![no_main]

use libfuzzer_sys::fuzz_target;
use swoop_core::course::Course;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(course) = Course::parse(text, "fuzz") {
        let again = Course::parse(&course.to_toml(), "fuzz round trip").expect("a parsed course re-parses");
        assert_eq!(again, course);
    }
});
