//! Print one episode of the flatness prior on one turn, step by step.
use swoop_core::control::PrimitiveFlyer;
use swoop_core::course::Course;
use swoop_core::dynamics::{allocate, Environment};
use swoop_core::learning::{entry_state, flatness_profiles};
use swoop_core::maneuver::Maneuver;
use swoop_core::mission::{Mission, MissionConfig};
use swoop_core::vehicle::Vehicle;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let course = Course::load(&args[1]).unwrap();
    let k: usize = args[2].parse().unwrap();
    let mission = Mission::plan(
        &course,
        &Vehicle::fpv250(),
        Mission::default_speed_scale(&course),
        &MissionConfig::default(),
    )
    .unwrap();
    let m = Maneuver::of_turn(&mission, &mission.turns[k]).unwrap();
    let p = flatness_profiles(&m, args[3].parse().unwrap(), 2).unwrap();
    println!(
        "entry v {:?} a {:?} T {:.3} n {}",
        m.entry_velocity_mps,
        m.entry_acceleration_mps2,
        p.duration_s,
        m.path_m.len()
    );
    println!(
        "roll {:?}\npitch {:?}\nyaw {:?}",
        p.roll_rad.0, p.pitch_rad.0, p.yaw_rate_radps.0
    );
    let flyer = PrimitiveFlyer::new(&mission.vehicle, p.clone(), 0.0, 0.0, m.state.curve());
    let mut s = entry_state(&mission.quad, &m);
    let steps = (p.duration_s / 1e-3) as usize;
    let mut cmd = nalgebra::Vector4::zeros();
    for i in 0..steps {
        let t = i as f64 * 1e-3;
        if i % 4 == 0 {
            cmd = allocate(&mission.vehicle, &flyer.wrench(t, &s));
        }
        if i % 50 == 0 {
            let idx = m.path_time_s.partition_point(|x| *x < t).min(m.path_m.len() - 1);
            let (r, pi, y) = s.attitude.euler_angles();
            let (rd, pd, yd) = flyer.desired_attitude(t).euler_angles();
            println!("t {:.2} pos ({:.2},{:.2},{:.2}) nominal ({:.2},{:.2},{:.2}) v ({:.2},{:.2},{:.2}) rpy ({:.2},{:.2},{:.2}) des ({:.2},{:.2},{:.2})", t, s.position_m.x, s.position_m.y, s.position_m.z, m.path_m[idx].x, m.path_m[idx].y, m.path_m[idx].z, s.velocity_mps.x, s.velocity_mps.y, s.velocity_mps.z, r, pi, y, rd, pd, yd);
        }
        s = mission.quad.step(&s, &cmd, &Environment::default(), 1e-3);
    }
    println!(
        "end ({:.2},{:.2},{:.2}) goal {:?}",
        s.position_m.x,
        s.position_m.y,
        s.position_m.z,
        m.local_goal_m()
    );
}
