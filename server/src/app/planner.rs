//! Plan: the baseline pipeline (A* → shortening → minimum snap → repair) for
//! a built-in course or an inline world, and for each turn of the nominal
//! path the maneuver state and the switch's decision.

use super::input::{self, finite, vec3, ClosureInput, PlanInput, WorldInput};
use super::library::LookupAnswer;
use super::{App, AppError, AppResult, PLAN_VOXELS_PER_PERMIT};
use crate::rest::schema;
use serde::Serialize;
use std::sync::Arc;
use swoop_core::course::{Course, CourseError, Gate, BUILTIN};
use swoop_core::geometry::Aabb;
use swoop_core::maneuver::{Maneuver, ManeuverState};
use swoop_core::mission::{Mission, MissionConfig, MissionError};
use swoop_core::Vector3;
use utoipa::ToSchema;

/// Largest occupancy grid a request may ask for (voxels), so one request
/// cannot take the server's memory.
pub const MAX_GRID_VOXELS: f64 = 20e6;
/// Most trajectory samples in one answer.
pub const MAX_SAMPLES: f64 = 100_000.0;

/// One sample of the planned trajectory (world frame).
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(as = TrajectorySample)]
pub struct TrajectoryPoint {
    pub t_s: f64,
    #[schema(value_type = schema::Vec3)]
    pub position_m: [f64; 3],
    #[schema(value_type = schema::Vec3)]
    pub velocity_mps: [f64; 3],
    #[schema(value_type = schema::Vec3)]
    pub acceleration_mps2: [f64; 3],
}

/// One turn of the nominal path, its maneuver state and the switch's decision.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(as = PlannedTurn)]
pub struct PlannedTurnAnswer {
    /// The turn's position along the path.
    pub index: u32,
    /// The path's corner at the turn (world frame, m).
    #[schema(value_type = schema::Vec3)]
    pub corner_m: [f64; 3],
    pub turn_angle_deg: f64,
    /// When the nominal trajectory enters the turn (s).
    pub entry_time_s: f64,
    /// When it leaves the turn (s).
    pub exit_time_s: f64,
    /// The maneuver state as the nominal trajectory enters the turn; null
    /// when it cannot be fitted.
    #[schema(value_type = Option<schema::ManeuverState>)]
    pub state: Option<ManeuverState>,
    /// The switch's decision for that state; null when `state` is null.
    pub decision: Option<LookupAnswer>,
}

/// A planned trajectory with its turns.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(as = PlanResponse)]
pub struct PlanAnswer {
    /// The time scale used.
    pub speed_scale: f64,
    pub duration_s: f64,
    /// Length of the nominal path (m).
    pub length_m: f64,
    /// The shortened path's corners, start to goal (m).
    #[schema(value_type = Vec<schema::Vec3>)]
    pub waypoints_m: Vec<[f64; 3]>,
    /// The trajectory sampled every `sample_interval_s`, and at its end.
    pub samples: Vec<TrajectoryPoint>,
    pub turns: Vec<PlannedTurnAnswer>,
}

fn arr(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// An inline world as a validated course (errors under `obstacles.`); pub
/// so the fuzz targets can reach it without a store.
pub fn world_course(w: &WorldInput, start: Vector3<f64>, goal: Vector3<f64>) -> AppResult<Course> {
    let b = input::required("obstacles.bounds", w.bounds)?;
    let boxed = |field: &str, b: &super::input::BoxInput| -> AppResult<Aabb> {
        Ok(Aabb::new(
            vec3(&format!("{field}.min_m"), b.min_m)?,
            vec3(&format!("{field}.max_m"), b.max_m)?,
        ))
    };
    let bounds = boxed("obstacles.bounds", &b)?;
    // 0 means the default, as an unset proto3 double does.
    let resolution = match w.grid_resolution_m.filter(|r| *r != 0.0) {
        None => 0.1,
        Some(r) => finite("obstacles.grid_resolution_m", r)?,
    };
    if resolution < 0.02 {
        return Err(AppError::invalid(
            "obstacles.grid_resolution_m",
            format!("must be at least 0.02 m, got {resolution}"),
        ));
    }
    let extent = bounds.max - bounds.min;
    let voxels = (extent.x / resolution) * (extent.y / resolution) * (extent.z / resolution);
    if voxels > MAX_GRID_VOXELS {
        return Err(AppError::invalid(
            "obstacles.grid_resolution_m",
            format!("the bounds at this resolution make {voxels:.0} voxels; at most {MAX_GRID_VOXELS:.0}"),
        ));
    }
    let course = Course {
        name: "request".into(),
        description: String::new(),
        bounds,
        start,
        goal,
        gates: w
            .gates_m
            .iter()
            .enumerate()
            .map(|(i, g)| {
                Ok(Gate {
                    position: vec3(&format!("obstacles.gates_m[{i}]"), *g)?,
                    direction: None,
                    frame: None,
                })
            })
            .collect::<AppResult<_>>()?,
        obstacles: w
            .obstacles
            .iter()
            .enumerate()
            .map(|(i, o)| boxed(&format!("obstacles.obstacles[{i}]"), o))
            .collect::<AppResult<_>>()?,
        grid_resolution_m: resolution,
        baseline: None,
    };
    // The course file's own validation (inside bounds, start/goal free…),
    // with its field names under `obstacles.`.
    Course::parse(&course.to_toml(), "request").map_err(|e| match e {
        CourseError::Invalid { field, message, .. } => AppError::invalid(format!("obstacles.{field}"), message),
        other => AppError::invalid("obstacles", other.to_string()),
    })
}

impl App {
    pub async fn plan(self: &Arc<Self>, req: PlanInput) -> AppResult<PlanAnswer> {
        self.serving.note_request();
        let closure = ClosureInput::parse(req.closure.as_ref(), "closure")?;
        let start = req.start_m.map(|p| vec3("start_m", p)).transpose()?;
        let goal = req.goal_m.map(|p| vec3("goal_m", p)).transpose()?;
        // Where a failed plan's blame goes: the course, or the inline world.
        let world_field = if req.obstacles.is_some() { "obstacles" } else { "course" };
        let course = match (&req.course, &req.obstacles) {
            (Some(_), Some(_)) => return Err(AppError::invalid("course", "give either `course` or `obstacles`")),
            (None, None) => return Err(AppError::invalid("course", "needs `course` or `obstacles`")),
            (Some(name), None) => {
                if !BUILTIN.iter().any(|(n, _)| *n == name.as_str()) {
                    let names: Vec<&str> = BUILTIN.iter().map(|(n, _)| *n).collect();
                    return Err(AppError::invalid(
                        "course",
                        format!("unknown course `{name}`; built-in courses: {}", names.join(", ")),
                    ));
                }
                let mut c = Course::load(name).map_err(|e| AppError::Internal(e.to_string()))?;
                if start.is_some() || goal.is_some() {
                    c.start = start.unwrap_or(c.start);
                    c.goal = goal.unwrap_or(c.goal);
                    c = Course::parse(&c.to_toml(), name).map_err(|e| match e {
                        CourseError::Invalid { field, message, .. } => AppError::invalid(format!("{field}_m"), message),
                        other => AppError::invalid("course", other.to_string()),
                    })?;
                }
                c
            }
            (None, Some(world)) => world_course(
                world,
                input::required("start_m", start)?,
                input::required("goal_m", goal)?,
            )?,
        };
        let speed_scale = match req.speed_scale {
            Some(s) => {
                let s = finite("speed_scale", s)?;
                if !(0.01..=100.0).contains(&s) {
                    return Err(AppError::invalid(
                        "speed_scale",
                        format!("must be in [0.01, 100], got {s}"),
                    ));
                }
                s
            }
            None => Mission::default_speed_scale(&course),
        };
        let interval = match req.sample_interval_s.filter(|i| *i != 0.0) {
            None => 0.1,
            Some(i) => finite("sample_interval_s", i)?,
        };
        if interval < 0.001 {
            return Err(AppError::invalid(
                "sample_interval_s",
                format!("must be at least 0.001 s, got {interval}"),
            ));
        }
        let vehicle = self.vehicle.clone();
        // The grid's memory and time grow with its voxels: plans in flight
        // share a budget of them, and a plan waits (within its request's
        // timeout) for its share.
        let extent = course.bounds.max - course.bounds.min;
        let voxels = (extent.x * extent.y * extent.z / course.grid_resolution_m.powi(3)).max(1.0);
        let permits = (voxels as u64)
            .div_ceil(PLAN_VOXELS_PER_PERMIT)
            .clamp(1, u32::MAX as u64) as u32;
        let budget = Arc::clone(&self.plan_voxels);
        let permits = permits.min(super::plan_budget_permits(&self.limits));
        let _share = budget
            .acquire_many_owned(permits)
            .await
            .map_err(|_| AppError::Unavailable("the server is shutting down".into()))?;
        // Planning is CPU work (tens of ms to seconds): on the bounded pool.
        let mission = self
            .on_cpu(move || Mission::plan(&course, &vehicle, speed_scale, &MissionConfig::default()))
            .await?
            .map_err(|e| match e {
                MissionError::SpeedScale(s) => AppError::invalid("speed_scale", format!("invalid speed scale {s}")),
                MissionError::Plan(p) => AppError::invalid(world_field, format!("no collision-free plan: {p}")),
            })?;
        let trajectory = &mission.plan.trajectory;
        let duration_s = trajectory.duration_s();
        if duration_s / interval > MAX_SAMPLES {
            return Err(AppError::invalid(
                "sample_interval_s",
                format!("would give more than {MAX_SAMPLES:.0} samples over {duration_s:.1} s"),
            ));
        }
        let count = (duration_s / interval).floor() as usize;
        let samples = (0..=count)
            .map(|i| (i as f64 * interval).min(duration_s))
            .chain((count as f64 * interval < duration_s).then_some(duration_s))
            .map(|t| {
                let s = trajectory.sample(t);
                TrajectoryPoint {
                    t_s: t,
                    position_m: arr(&s.pos),
                    velocity_mps: arr(&s.vel),
                    acceleration_mps2: arr(&s.acc),
                }
            })
            .collect();
        let mut turns: Vec<PlannedTurnAnswer> = mission
            .turns
            .iter()
            .map(|t| {
                let state = Maneuver::of_turn(&mission, t).map(|m| m.state);
                let decision = state.as_ref().map(|s| self.index.lookup(s, &closure));
                PlannedTurnAnswer {
                    index: t.index as u32,
                    corner_m: arr(&t.corner_m),
                    turn_angle_deg: t.turn_angle_deg,
                    entry_time_s: t.entry_ref_time_s,
                    exit_time_s: t.exit_ref_time_s,
                    state,
                    decision,
                }
            })
            .collect();
        let mut decisions: Vec<_> = turns.iter_mut().filter_map(|t| t.decision.take()).collect();
        self.fill_details(&mut decisions).await?;
        let mut decisions = decisions.into_iter();
        for t in turns.iter_mut().filter(|t| t.state.is_some()) {
            t.decision = decisions.next();
        }
        Ok(PlanAnswer {
            speed_scale,
            duration_s,
            length_m: mission.path.length_m(),
            waypoints_m: trajectory.waypoints().iter().map(arr).collect(),
            samples,
            turns,
        })
    }
}
