//! Print a course's plan: waypoints, knot times and detected turns.
//! `cargo run --release -p swoop-core --example inspect_plan -- maze [speed_scale]`

use swoop_core::course::Course;
use swoop_core::mission::{Mission, MissionConfig};
use swoop_core::vehicle::Vehicle;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let course = Course::load(args.get(1).map_or("maze", |s| s.as_str())).expect("course");
    let scale = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1.0);
    let m = Mission::plan(&course, &Vehicle::fpv250(), scale, &MissionConfig::default()).expect("plan");
    let traj = &m.plan.trajectory;
    println!(
        "astar voxels {} waypoints {} duration {:.2} s length {:.2} m",
        m.plan.astar_path.len(),
        traj.waypoints().len(),
        traj.duration_s(),
        m.path.length_m()
    );
    for (w, t) in traj.waypoints().iter().zip(traj.knot_times()) {
        println!("  t {:>6.2}  ({:.2}, {:.2}, {:.2})", t, w.x, w.y, w.z);
    }
    for turn in &m.turns {
        println!(
            "turn {} corner ({:.2},{:.2},{:.2}) angle {:.1} dir {:.1} dz {:.2} arc {:.2}..{:.2}",
            turn.index,
            turn.corner_m.x,
            turn.corner_m.y,
            turn.corner_m.z,
            turn.turn_angle_deg,
            turn.direction_change_deg,
            turn.altitude_change_m,
            turn.entry_arc_m,
            turn.exit_arc_m
        );
    }
}
