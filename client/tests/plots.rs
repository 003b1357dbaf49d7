//! The plots the CLI draws: valid SVG, and saying what their titles say
//! (axes with units, legends, the primitive's authority shaded).

mod support;

use support::svg::{assert_well_formed_svg, texts};
use support::{json, maze_library, server_with_maze, swoop};

fn assert_says(svg: &str, needles: &[&str]) {
    assert_well_formed_svg(svg);
    let words = texts(svg);
    for needle in needles {
        assert!(words.iter().any(|w| w.contains(needle)), "{needle:?} not in {words:?}");
    }
}

#[test]
fn compare_and_fly_draw_the_flights() {
    let dir = tempfile::tempdir().unwrap();
    let plots = dir.path().join("plots");
    let out = swoop(&[
        "compare",
        "--course",
        "maze",
        "--library",
        maze_library().to_str().unwrap(),
        "--plot",
        plots.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", support::stderr(&out));
    assert!(support::stderr(&out).contains("maze-compare.svg"));
    let svg = std::fs::read_to_string(plots.join("maze-compare.svg")).unwrap();
    assert_says(
        &svg,
        &[
            "maze at speed scale",
            "baseline vs agent",
            "Top view: reference and flown paths",
            "Side view: reference and flown paths",
            "x (m)",
            "y (m)",
            "z (m)",
            "Deviation from the nominal path",
            "deviation (m)",
            "time (s)",
            "primitive has authority",
            "Execution time per turn",
            "execution time (s)",
            "agent: primitive-flown turn",
            "reference (minimum snap)",
        ],
    );
    // The shading is there: spans of the agent's primitive authority.
    assert!(svg.matches("fill=\"#f2a541\"").count() > 3);

    let out = swoop(&["fly", "--course", "lab", "--plot", plots.to_str().unwrap(), "--json"]);
    json(&out);
    let svg = std::fs::read_to_string(plots.join("lab-baseline.svg")).unwrap();
    assert_says(
        &svg,
        &["lab at speed scale", "baseline flown", "Execution time per turn"],
    );
}

#[test]
fn library_plot_draws_a_maneuvers_explored_profiles() {
    let server = server_with_maze();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("deep").join("m1.svg");
    let v = json(&swoop(&[
        "library",
        "plot",
        "--server",
        &server.url,
        "--maneuver",
        "1",
        "--out",
        file.to_str().unwrap(),
        "--json",
    ]));
    let drawn = v["primitives"].as_u64().unwrap();
    assert!(drawn > 1, "{v}");
    let svg = std::fs::read_to_string(&file).unwrap();
    assert_says(
        &svg,
        &[
            "Maneuver 1",
            "explored primitives",
            "Roll profiles",
            "roll φ (deg)",
            "Pitch profiles",
            "Yaw-rate profiles",
            "yaw rate ψ̇ (deg/s)",
            "time into the primitive (s)",
            "best: Q",
        ],
    );
    // One curve per explored primitive in each of the three panels.
    assert_eq!(svg.matches("<path").count() as u64, 3 * drawn);

    let out = swoop(&[
        "library",
        "plot",
        "--server",
        &server.url,
        "--maneuver",
        "99999",
        "--out",
        file.to_str().unwrap(),
    ]);
    support::assert_one_line_error(&out, "99999");
}
