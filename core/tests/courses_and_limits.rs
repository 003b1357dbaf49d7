//! The three courses meet their descriptions, and the baseline is at its
//! limit on each: the stored speed scale completes, ~10% faster does not.

use swoop_core::course::Course;
use swoop_core::mission::{fly, BaselinePilot, FlightOptions, LimitSearch, Mission, MissionConfig};
use swoop_core::vehicle::Vehicle;

fn mission(name: &str) -> Mission {
    let course = Course::load(name).unwrap();
    let scale = course
        .baseline
        .as_ref()
        .expect("course stores the baseline limit (swoop tune --write)")
        .speed_scale;
    Mission::plan(&course, &Vehicle::fpv250(), scale, &MissionConfig::default()).unwrap()
}

/// The flights that define "completes without a crash" for the limit search:
/// `LimitSearch::default()`'s scenarios (nominal, seeds, the mass corners).
fn all_succeed(m: &Mission) -> Result<(), String> {
    LimitSearch::default().check(m, &FlightOptions::default()).map(|_| ())
}

fn assert_at_limit(name: &str) {
    let m = mission(name);
    if let Err(why) = all_succeed(&m) {
        panic!("{name} fails at its stored limit {}: {why}", m.speed_scale);
    }
    let faster = m.at_speed_scale(m.speed_scale * 1.1).unwrap();
    assert!(
        all_succeed(&faster).is_err(),
        "{name} still completes 10% above its limit ({})",
        faster.speed_scale
    );
}

#[test]
fn baseline_is_at_its_limit_on_the_maze() {
    assert_at_limit("maze");
}

#[test]
fn baseline_is_at_its_limit_on_racing() {
    assert_at_limit("racing");
}

#[test]
fn baseline_is_at_its_limit_in_the_lab() {
    assert_at_limit("lab");
}

#[test]
fn maze_has_eight_turns_four_of_them_right_angles_or_sharper_at_one_altitude() {
    let m = mission("maze");
    assert!(m.turns.len() >= 8, "{} turns", m.turns.len());
    let sharp = m.turns.iter().filter(|t| t.turn_angle_deg.abs() >= 90.0).count();
    assert!(sharp >= 4, "{sharp} turns of 90° or more");
    let z: Vec<f64> = m.path.points().iter().map(|p| p.z).collect();
    let (lo, hi) = z.iter().fold((f64::MAX, f64::MIN), |(a, b), z| (a.min(*z), b.max(*z)));
    assert!(hi - lo < 0.1, "maze altitude varies by {} m", hi - lo);
}

#[test]
fn racing_has_sharp_turns_and_sudden_climbs() {
    let m = mission("racing");
    assert!(m.turns.iter().filter(|t| t.turn_angle_deg.abs() >= 90.0).count() >= 2);
    // "Sudden": 1.5 m of altitude within 4 m of path.
    let pts = m.path.points();
    let window = (4.0 / swoop_core::mission::PATH_SPACING_M) as usize;
    let sudden = (0..pts.len().saturating_sub(window)).any(|i| (pts[i + window].z - pts[i].z).abs() >= 1.5);
    assert!(sudden, "no altitude change of 1.5 m within 4 m of path");
}

#[test]
fn lab_fits_nine_square_metres_with_turns_and_altitude_changes() {
    let m = mission("lab");
    let size = m.course.bounds.size();
    assert!(size.x * size.y <= 9.0 + 1e-9);
    assert!(m.turns.len() >= 3);
    let z: Vec<f64> = m.path.points().iter().map(|p| p.z).collect();
    let (lo, hi) = z.iter().fold((f64::MAX, f64::MIN), |(a, b), z| (a.min(*z), b.max(*z)));
    assert!(hi - lo >= 0.5, "lab altitude range {} m", hi - lo);
}

#[test]
fn seeded_flights_are_reproducible_and_differ_between_seeds() {
    let m = mission("lab");
    let opts = |seed| FlightOptions {
        seed: Some(seed),
        ..FlightOptions::default()
    };
    let (a, _) = fly(&m, &mut BaselinePilot::new(&m), &opts(3));
    let (b, _) = fly(&m, &mut BaselinePilot::new(&m), &opts(3));
    let (c, _) = fly(&m, &mut BaselinePilot::new(&m), &opts(4));
    assert_eq!(a, b);
    assert_ne!(a.mean_deviation_m, c.mean_deviation_m);
}

#[test]
fn a_pinned_mass_overrides_the_seeds_draw_and_the_search_flies_the_mass_corners() {
    let m = mission("maze");
    let run = |seed, mass_scale| {
        fly(
            &m,
            &mut BaselinePilot::new(&m),
            &FlightOptions {
                seed,
                mass_scale,
                ..FlightOptions::default()
            },
        )
        .0
    };
    assert_eq!(
        run(None, Some(1.0)),
        run(None, None),
        "nominal mass is the nominal flight"
    );
    let heavy = run(Some(3), Some(1.05));
    assert_ne!(heavy, run(Some(3), None));
    assert_ne!(
        heavy.mean_deviation_m,
        run(None, Some(1.05)).mean_deviation_m,
        "the seed still draws gusts"
    );
    let search = LimitSearch::default();
    let masses: Vec<Option<f64>> = search.scenarios.iter().map(|s| s.mass_scale).collect();
    assert!(
        masses.contains(&Some(1.05)) && masses.contains(&Some(0.95)),
        "{}",
        search.describe()
    );
    assert!(
        search.describe().starts_with("nominal; seed 1;"),
        "{}",
        search.describe()
    );
}

#[test]
fn trace_has_one_row_per_physics_step_and_the_stated_columns() {
    let m = mission("lab");
    let options = FlightOptions {
        record_trace: true,
        ..FlightOptions::default()
    };
    let (report, trace) = fly(&m, &mut BaselinePilot::new(&m), &options);
    let nav = report.navigation_time_s.unwrap();
    assert_eq!(trace.len(), (nav / options.physics_dt_s).round() as usize + 1);
    let header = swoop_core::mission::TraceRow::CSV_HEADER;
    assert_eq!(header.split(',').count(), trace[0].csv_line().split(',').count());
    assert!(
        header.starts_with("t_s,x_m,y_m,z_m,vx_mps,vy_mps,vz_mps,qw,qx,qy,qz,wx_radps,wy_radps,wz_radps,w1_cmd_radps")
    );
}

#[test]
fn a_re_timed_mission_finds_its_turns_with_its_own_rules() {
    let course = Course::load("lab").unwrap();
    let mut config = MissionConfig::default();
    config.turn_rules.span_m = 0.6;
    let m = Mission::plan(&course, &Vehicle::fpv250(), 2.0, &config).unwrap();
    let faster = m.at_speed_scale(2.5).unwrap();
    // Arc length does not change with time scaling, so neither do the turns'
    // entries and exits, if the 0.6 m span is kept (the default is 1 m). The
    // path is sampled every centimetre: a turn may move by one sample.
    assert_eq!(faster.turns.len(), m.turns.len());
    let moved_m = |a: &Mission, b: &Mission| {
        a.turns
            .iter()
            .zip(&b.turns)
            .map(|(x, y)| {
                (x.entry_arc_m - y.entry_arc_m)
                    .abs()
                    .max((x.exit_arc_m - y.exit_arc_m).abs())
            })
            .fold(0.0, f64::max)
    };
    assert!(
        moved_m(&m, &faster) <= 0.011,
        "turns moved by {} m",
        moved_m(&m, &faster)
    );
    // …and the defaults would have found other turns (else this test could not fail).
    let default = Mission::plan(&course, &Vehicle::fpv250(), 2.0, &MissionConfig::default()).unwrap();
    assert_eq!(default.turns.len(), m.turns.len());
    assert!(moved_m(&m, &default) > 0.1, "the 0.6 m span changes no turn");
}
