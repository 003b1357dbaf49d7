//! The gRPC transport (tonic): the library, planner and training services,
//! the standard health service and reflection, all on one listener.

pub mod convert;
mod error;
mod services;

pub use error::status;

use crate::app::App;
use crate::metrics::MetricsLayer;
use services::Api;
use std::sync::Arc;
use swoop_proto::v1 as pb;
use tonic::service::Routes;

/// Largest gRPC message either way: a whole exported library travels in one.
pub const MAX_MESSAGE_BYTES: usize = 256 * 1024 * 1024;

/// The routes of every service, ready for `Server::builder().add_routes`.
pub async fn routes(app: Arc<App>) -> anyhow::Result<Routes> {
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
            pb::library_service_server::LibraryServiceServer::new(api.clone())
                .max_decoding_message_size(MAX_MESSAGE_BYTES)
                .max_encoding_message_size(MAX_MESSAGE_BYTES),
        )
        .add_service(pb::planner_service_server::PlannerServiceServer::new(api.clone()))
        .add_service(pb::training_service_server::TrainingServiceServer::new(api))
        .add_service(health)
        .add_service(reflection);
    Ok(routes.routes())
}

pub fn metrics_layer(app: &App) -> MetricsLayer {
    MetricsLayer::grpc(Arc::clone(&app.metrics))
}
