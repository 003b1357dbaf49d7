//! Who may call what: API keys with roles (`reader` < `vehicle` <
//! `operator`), the access table of every route and RPC, and the check both
//! transports run before a handler sees a request.

mod authority;
mod keys;
pub mod policy;
mod role;
mod source;

pub use authority::{Authority, Transport};
pub use keys::{parse_key_list, ApiKey, Caller, KeyEntry, KeySet, MIN_SECRET_CHARS};
pub use policy::Access;
pub use role::Role;
pub use source::KeySource;
