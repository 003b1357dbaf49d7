//! The simulator's hot loop and a whole flight.
//! `cargo bench -p swoop-core --bench flight`

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use swoop_core::course::Course;
use swoop_core::dynamics::{allocate, Environment, Quadrotor, State, Wrench};
use swoop_core::mission::{fly, BaselinePilot, FlightOptions, Mission, MissionConfig};
use swoop_core::vehicle::Vehicle;
use swoop_core::Vector3;

fn rk4_step(c: &mut Criterion) {
    let vehicle = Vehicle::fpv250();
    let quad = Quadrotor::new(vehicle.clone());
    let env = Environment::default();
    let mut state = State::at_rest(Vector3::new(0.0, 0.0, 1.0), vehicle.hover_rotor_speed_radps());
    state.body_rate_radps = Vector3::new(0.3, -0.2, 0.5);
    let wrench = Wrench {
        thrust_n: 4.5,
        torque_nm: Vector3::new(0.01, -0.02, 0.001),
    };
    c.bench_function("rk4 step (eq 4 mixer and motor lag inside)", |b| {
        let cmd = allocate(&vehicle, &wrench);
        b.iter(|| {
            state = quad.step(black_box(&state), &cmd, &env, 1e-3);
            state
        })
    });
    c.bench_function("state copy (harness floor)", |b| {
        b.iter(|| {
            let mut s = *black_box(&state);
            s.position_m.x += 1e-12;
            state = s;
            state
        })
    });
    c.bench_function("control allocation (inverse mixer)", |b| {
        b.iter(|| allocate(&vehicle, black_box(&wrench)))
    });
    c.bench_function("rk4 step + control allocation", |b| {
        b.iter(|| {
            let cmd = allocate(&vehicle, black_box(&wrench));
            state = quad.step(black_box(&state), &cmd, &env, 1e-3);
            state
        })
    });
}

fn maze_flight(c: &mut Criterion) {
    let course = Course::load("maze").unwrap();
    let scale = Mission::default_speed_scale(&course);
    let mission = Mission::plan(&course, &Vehicle::fpv250(), scale, &MissionConfig::default()).unwrap();
    let mut group = c.benchmark_group("flight");
    group.sample_size(20);
    group.bench_function("baseline maze flight at its limit", |b| {
        b.iter(|| fly(&mission, &mut BaselinePilot::new(&mission), &FlightOptions::default()).0)
    });
    group.finish();
}

criterion_group!(benches, rk4_step, maze_flight);
criterion_main!(benches);
