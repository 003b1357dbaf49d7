//! Planning cost of the maze: the whole baseline pipeline, its stages on
//! their own, and one trajectory sample (the controller's per-tick cost).
//! Target: the whole plan in ≤ 50 ms (release).

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use swoop_core::course::Course;
use swoop_core::planning::{plan_path, OccupancyGrid};
use swoop_core::trajectory::{min_snap, nominal_durations, plan_course};

const INFLATE_M: f64 = 0.2;

fn planning(c: &mut Criterion) {
    let maze = Course::load("maze").expect("built-in maze");
    let plan = plan_course(&maze, INFLATE_M, 1.0).expect("maze plans");
    eprintln!(
        "maze: {} voxels ({} occupied), {} A* points, {} waypoints, {:.1} s nominal",
        plan.grid.voxel_count(),
        plan.grid.occupied_count(),
        plan.astar_path.len(),
        plan.waypoints.len(),
        plan.trajectory.duration_s()
    );

    c.bench_function("maze/plan_course", |b| {
        b.iter(|| plan_course(black_box(&maze), INFLATE_M, 1.0).unwrap())
    });
    c.bench_function("maze/grid", |b| {
        b.iter(|| OccupancyGrid::from_course(black_box(&maze), INFLATE_M))
    });
    let grid = OccupancyGrid::from_course(&maze, INFLATE_M);
    c.bench_function("maze/astar_and_shortcut", |b| {
        b.iter(|| plan_path(black_box(&maze), &grid).unwrap())
    });
    let waypoints = plan.waypoints.clone();
    let durations = nominal_durations(&waypoints);
    c.bench_function("maze/min_snap", |b| {
        b.iter(|| min_snap(black_box(&waypoints), black_box(&durations)).unwrap())
    });
    c.bench_function("maze/sample", |b| {
        let t = &plan.trajectory;
        let mut time = 0.0;
        b.iter(|| {
            time = (time + 0.00137) % t.duration_s();
            t.sample(black_box(time))
        })
    });
}

criterion_group!(benches, planning);
criterion_main!(benches);
