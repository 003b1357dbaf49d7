//! The gRPC transport (tonic): the library, planner and training services,
//! the standard health service and reflection, all on one listener.

pub mod convert;
mod error;
mod guard;
mod services;

pub use error::status;

use crate::app::App;
use crate::metrics::{MetricsLayer, MetricsService};
use services::Api;
use std::sync::Arc;
use swoop_proto::v1 as pb;
use tonic::service::Routes;

/// Every service behind the guard (keys, per-method message limits,
/// shedding, timeouts) and the metrics layer, ready to serve connections.
pub async fn service(app: Arc<App>) -> anyhow::Result<MetricsService<guard::Guard<Routes>>> {
    let routes = routes(Arc::clone(&app)).await?;
    let guarded = tower::ServiceBuilder::new()
        .layer(metrics_layer(&app))
        .layer(guard::GuardLayer { app })
        .service(routes.prepare());
    Ok(guarded)
}

/// The routes of every service.
async fn routes(app: Arc<App>) -> anyhow::Result<Routes> {
    let body = app.limits.body.clone();
    let api = Api { app };
    let (health_reporter, health) = tonic_health::server::health_reporter();
    health_reporter
        .set_serving::<pb::library_service_server::LibraryServiceServer<Api>>()
        .await;
    health_reporter
        .set_serving::<pb::planner_service_server::PlannerServiceServer<Api>>()
        .await;
    health_reporter
        .set_serving::<pb::training_service_server::TrainingServiceServer<Api>>()
        .await;
    let reflection = tonic_reflection::server::Builder::configure()
        .register_encoded_file_descriptor_set(swoop_proto::FILE_DESCRIPTOR_SET)
        .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
        .build_v1()?;
    let mut routes = Routes::builder();
    routes
        .add_service(
            // The service-wide bound is its largest method's (ImportLibrary;
            // an export answers as large; a stream's chunks are smaller);
            // the guard holds each method to its own.
            pb::library_service_server::LibraryServiceServer::new(api.clone())
                .max_decoding_message_size(body.library_service_message_bytes())
                .max_encoding_message_size(body.library_service_message_bytes()),
        )
        .add_service(
            pb::planner_service_server::PlannerServiceServer::new(api.clone())
                .max_decoding_message_size(body.plan_bytes)
                .max_encoding_message_size(body.library_service_message_bytes()),
        )
        .add_service(
            pb::training_service_server::TrainingServiceServer::new(api).max_decoding_message_size(body.small_bytes),
        )
        .add_service(health)
        .add_service(reflection);
    Ok(routes.routes())
}

pub fn metrics_layer(app: &App) -> MetricsLayer {
    MetricsLayer::grpc(Arc::clone(&app.metrics))
}
