//! The three gRPC services over the application layer.

use super::convert::*;
use super::error::status;
use crate::app::input::{
    BatchLookupInput, ImportInput, ListJobsInput, ListManeuversInput, ListPrimitivesInput, LookupInput,
    OutcomeKeyInput, OutcomeMeasureInput, PlanInput, ReportOutcomeInput, SubmitJobInput,
};
use crate::app::{App, AppError, ExportChunk};
use futures::{Stream, StreamExt};
use std::pin::Pin;
use std::sync::Arc;
use swoop_proto::v1 as pb;
use tonic::{Request, Response, Status};

type Reply<T> = Result<Response<T>, Status>;

#[derive(Clone)]
pub struct Api {
    pub app: Arc<App>,
}

#[tonic::async_trait]
impl pb::library_service_server::LibraryService for Api {
    async fn lookup(&self, req: Request<pb::LookupRequest>) -> Reply<pb::LookupResponse> {
        let r = req.into_inner();
        let input = LookupInput {
            state: r.state.as_ref().map(state_in),
            closure: r.closure.as_ref().map(closure_in),
            alternatives: Some(r.alternatives),
        };
        let a = self.app.lookup(&input).await.map_err(status)?;
        Ok(Response::new(lookup_out(&a)))
    }

    async fn batch_lookup(&self, req: Request<pb::BatchLookupRequest>) -> Reply<pb::BatchLookupResponse> {
        let r = req.into_inner();
        let input = BatchLookupInput {
            states: r.states.iter().map(state_in).collect(),
            closure: r.closure.as_ref().map(closure_in),
        };
        let answers = self.app.batch_lookup(&input).await.map_err(status)?;
        Ok(Response::new(pb::BatchLookupResponse {
            results: answers.iter().map(lookup_out).collect(),
        }))
    }

    async fn get_maneuver(&self, req: Request<pb::GetManeuverRequest>) -> Reply<pb::Maneuver> {
        let m = self.app.get_maneuver(req.into_inner().id).await.map_err(status)?;
        Ok(Response::new(maneuver_out(&m)))
    }

    async fn list_maneuvers(&self, req: Request<pb::ListManeuversRequest>) -> Reply<pb::ListManeuversResponse> {
        let r = req.into_inner();
        let input = ListManeuversInput {
            page_size: r.page_size,
            page_token: r.page_token,
            entry_speed_mps: range_in(r.entry_speed_mps.as_ref()),
            turn_angle_deg: range_in(r.turn_angle_deg.as_ref()),
            altitude_change_m: range_in(r.altitude_change_m.as_ref()),
            job_id: r.job_id,
        };
        let page = self.app.list_maneuvers(&input).await.map_err(status)?;
        Ok(Response::new(pb::ListManeuversResponse {
            maneuvers: page.items.iter().map(maneuver_out).collect(),
            next_page_token: page.next_page_token,
        }))
    }

    async fn get_primitive(&self, req: Request<pb::GetPrimitiveRequest>) -> Reply<pb::PrimitiveRecord> {
        let p = self.app.get_primitive(req.into_inner().id).await.map_err(status)?;
        Ok(Response::new(primitive_record_out(&p)))
    }

    async fn list_primitives(&self, req: Request<pb::ListPrimitivesRequest>) -> Reply<pb::ListPrimitivesResponse> {
        let r = req.into_inner();
        let input = ListPrimitivesInput {
            maneuver_id: r.maneuver_id,
            page_size: r.page_size,
            page_token: r.page_token,
            q: range_in(r.q.as_ref()),
        };
        let page = self.app.list_primitives(&input).await.map_err(status)?;
        Ok(Response::new(pb::ListPrimitivesResponse {
            primitives: page.items.iter().map(primitive_record_out).collect(),
            next_page_token: page.next_page_token,
        }))
    }

    async fn get_stats(&self, _req: Request<pb::GetStatsRequest>) -> Reply<pb::LibraryStats> {
        let s = self.app.stats().await.map_err(status)?;
        Ok(Response::new(stats_out(&s)))
    }

    async fn export_library(&self, _req: Request<pb::ExportLibraryRequest>) -> Reply<pb::ExportLibraryResponse> {
        let library_json = self.app.export().await.map_err(status)?;
        Ok(Response::new(pb::ExportLibraryResponse { library_json }))
    }

    async fn import_library(&self, req: Request<pb::ImportLibraryRequest>) -> Reply<pb::ImportLibraryResponse> {
        let r = req.into_inner();
        let input = ImportInput {
            library_json: r.library_json,
            replace: r.replace,
        };
        let s = self.app.import(&input).await.map_err(status)?;
        Ok(Response::new(pb::ImportLibraryResponse {
            maneuvers: s.maneuvers,
            primitives: s.primitives,
            maneuver_ids: s.maneuver_ids,
            duplicates: s.duplicates,
        }))
    }

    type ExportLibraryStreamStream = ChunkStream;

    async fn export_library_stream(&self, _req: Request<pb::ExportLibraryRequest>) -> Reply<ChunkStream> {
        let chunks = tokio_stream::wrappers::ReceiverStream::new(self.app.export_stream());
        let stream = chunks.map(|r| r.map(|c| library_chunk_out(&c)).map_err(status));
        Ok(Response::new(Box::pin(stream)))
    }

    async fn import_library_stream(
        &self,
        req: Request<tonic::Streaming<pb::ImportLibraryChunk>>,
    ) -> Reply<pb::ImportLibraryResponse> {
        let mut messages = req.into_inner();
        // `replace` comes with the first message; an empty stream is an empty file.
        let first = messages.message().await.map_err(|e| status(stream_error(e)))?;
        let replace = first.as_ref().is_some_and(|m| m.replace);
        let head = futures::stream::iter(first.map(|m| Ok(m.data)));
        let rest = messages.map(move |m| match m {
            Ok(m) if m.replace && !replace => Err(AppError::invalid(
                "replace",
                "only the stream's first message sets replace; a later one set it",
            )),
            Ok(m) => Ok(m.data),
            Err(e) => Err(stream_error(e)),
        });
        let s = self
            .app
            .import_stream(Box::pin(head.chain(rest)), replace)
            .await
            .map_err(status)?;
        Ok(Response::new(pb::ImportLibraryResponse {
            maneuvers: s.maneuvers,
            primitives: s.primitives,
            maneuver_ids: s.maneuver_ids,
            duplicates: s.duplicates,
        }))
    }

    async fn report_outcome(&self, req: Request<pb::ReportOutcomeRequest>) -> Reply<pb::ReportOutcomeResponse> {
        let r = req.into_inner();
        let input = ReportOutcomeInput {
            primitive_id: r.primitive_id,
            reward: r.reward,
            measure: r.measure.map(|m| OutcomeMeasureInput {
                time_s: m.time_s,
                mean_deviation_m: m.mean_deviation_m,
                goal_deviation_m: m.goal_deviation_m,
                crashed: m.crashed,
            }),
            key: r.key.map(|k| OutcomeKeyInput {
                vehicle_id: k.vehicle_id,
                flight_id: k.flight_id,
                turn: k.turn,
            }),
        };
        let receipt = self.app.report_outcome(&input).await.map_err(status)?;
        Ok(Response::new(pb::ReportOutcomeResponse {
            primitive: Some(primitive_record_out(&receipt.primitive)),
            counted: receipt.counted,
        }))
    }
}

#[tonic::async_trait]
impl pb::planner_service_server::PlannerService for Api {
    async fn plan(&self, req: Request<pb::PlanRequest>) -> Reply<pb::PlanResponse> {
        let r = req.into_inner();
        let (course, obstacles) = match &r.world {
            Some(pb::plan_request::World::Course(c)) => (Some(c.clone()), None),
            Some(pb::plan_request::World::Obstacles(w)) => (None, Some(world_in(w))),
            None => (None, None),
        };
        let input = PlanInput {
            course,
            obstacles,
            start_m: r.start_m.as_ref().map(vec3_in),
            goal_m: r.goal_m.as_ref().map(vec3_in),
            speed_scale: r.speed_scale,
            closure: r.closure.as_ref().map(closure_in),
            sample_interval_s: (r.sample_interval_s != 0.0).then_some(r.sample_interval_s),
        };
        let plan = self.app.plan(input).await.map_err(status)?;
        Ok(Response::new(plan_out(&plan)))
    }
}

type ChunkStream = Pin<Box<dyn Stream<Item = Result<pb::LibraryChunk, Status>> + Send + 'static>>;

/// A streamed request that broke: over the method's limit (the guard's
/// count) stays RESOURCE_EXHAUSTED, anything else is bad input.
fn stream_error(e: Status) -> AppError {
    if e.code() == tonic::Code::ResourceExhausted {
        AppError::TooLarge {
            field: "body".into(),
            message: e.message().to_string(),
        }
    } else {
        AppError::invalid("body", format!("cannot read the request stream: {}", e.message()))
    }
}

fn library_chunk_out(c: &ExportChunk) -> pb::LibraryChunk {
    pb::LibraryChunk {
        data: c.bytes.clone(),
        totals: c.totals.map(|t| pb::ExportTotals {
            maneuvers: t.maneuvers,
            primitives: t.primitives,
            bytes: t.bytes,
        }),
    }
}

type JobStream = Pin<Box<dyn Stream<Item = Result<pb::Job, Status>> + Send + 'static>>;

#[tonic::async_trait]
impl pb::training_service_server::TrainingService for Api {
    async fn submit_job(&self, req: Request<pb::SubmitJobRequest>) -> Reply<pb::Job> {
        let input = SubmitJobInput {
            spec: req.into_inner().spec.as_ref().map(job_spec_in),
        };
        let job = self.app.submit_job(&input).await.map_err(status)?;
        Ok(Response::new(job_out(&job)))
    }

    async fn get_job(&self, req: Request<pb::GetJobRequest>) -> Reply<pb::Job> {
        let job = self.app.get_job(req.into_inner().id).await.map_err(status)?;
        Ok(Response::new(job_out(&job)))
    }

    async fn list_jobs(&self, req: Request<pb::ListJobsRequest>) -> Reply<pb::ListJobsResponse> {
        let r = req.into_inner();
        let input = ListJobsInput {
            page_size: r.page_size,
            page_token: r.page_token,
            state: job_state_in(r.state),
        };
        let page = self.app.list_jobs(&input).await.map_err(status)?;
        Ok(Response::new(pb::ListJobsResponse {
            jobs: page.items.iter().map(job_out).collect(),
            next_page_token: page.next_page_token,
        }))
    }

    async fn cancel_job(&self, req: Request<pb::CancelJobRequest>) -> Reply<pb::Job> {
        let job = self.app.cancel_job(req.into_inner().id).await.map_err(status)?;
        Ok(Response::new(job_out(&job)))
    }

    type WatchJobStream = JobStream;

    async fn watch_job(&self, req: Request<pb::WatchJobRequest>) -> Reply<JobStream> {
        let stream = self.app.watch_job(req.into_inner().id).await.map_err(status)?;
        let stream = stream.map(|r| r.map(|j| job_out(&j)).map_err(status));
        Ok(Response::new(Box::pin(stream)))
    }
}
