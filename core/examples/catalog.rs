use swoop_core::dynamics::Quadrotor;
use swoop_core::learning::{standard_catalog, train_all, LearningConfig};
use swoop_core::vehicle::Vehicle;
fn main() {
    let v = Vehicle::fpv250();
    let t0 = std::time::Instant::now();
    let c = standard_catalog(&v).unwrap();
    println!("{} maneuvers built in {:?}", c.len(), t0.elapsed());
    let t0 = std::time::Instant::now();
    let lib = train_all(&Quadrotor::new(v), &c, &LearningConfig::default(), 1, 2, &|_| {});
    let pos = lib
        .maneuvers
        .iter()
        .filter(|m| m.actions.iter().any(|a| a.q > 0.0))
        .count();
    println!("trained in {:?}; positive {pos}/{}", t0.elapsed(), lib.maneuvers.len());
    for m in lib.maneuvers.iter().take(72).step_by(6) {
        let b = &m.actions[m.best().unwrap()];
        println!(
            "{} u {:.2} T {:.2} nominal {:.2} q {:.2}",
            m.label, m.state.entry_speed_mps, b.primitive.duration_s, m.nominal_duration_s, b.q
        );
    }
}
