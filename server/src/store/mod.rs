//! The library store: one SQLite file (WAL) holding maneuvers, primitives
//! and training jobs, with the state space indexed by an R*Tree (filled in
//! after a bulk import, `space`).
//!
//! Write discipline: every write goes through a pool of exactly one
//! connection, so writers queue inside the process instead of racing for
//! SQLite's lock, and no caller ever sees SQLITE_BUSY; readers use their own
//! pool and, under WAL, never block the writer nor wait for it.

mod details;
mod export;
mod import;
mod index_load;
mod jobs;
mod maneuvers;
mod numbers;
mod point_reads;
mod raw;
mod rows;
mod space;
pub mod time;

pub use export::ExportPage;
pub use import::{BatchWritten, ImportBatch, ImportTx};
pub use jobs::{ClaimedJob, ItemCommit, JobListFilter};
pub use maneuvers::{Imported, ManeuverFilter, NewManeuver, OutcomeStored};
pub use point_reads::{PointRows, INLINE_IDS};

use point_reads::PointReaders;
use space::Space;

use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePool, SqlitePoolOptions, SqliteSynchronous};
use std::str::FromStr;
use std::sync::Arc;
use std::time::Duration;

// The sqlx errors are in the message, not chained as sources, so a report
// that prints the whole chain does not say the same thing three times.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("database error: {0}")]
    Database(sqlx::Error),
    #[error("database migration failed: {0}")]
    Migration(sqlx::migrate::MigrateError),
    /// From SQLite's C API directly (`raw`), with its message and code.
    #[error("database error: {0}")]
    Sqlite(String),
    #[error("stored data is corrupt: {0}")]
    Corrupt(String),
    #[error("invalid database URL `{url}`: {message}")]
    Url { url: String, message: String },
    /// No connection came free in the pool's wait: held by long work (the
    /// single writer by an import of a large library, readers by exports).
    #[error("the library's store is busy with long work (such as an import or exports); retry later")]
    Busy,
}

impl From<sqlx::Error> for StoreError {
    fn from(e: sqlx::Error) -> Self {
        match e {
            sqlx::Error::PoolTimedOut => StoreError::Busy,
            e => StoreError::Database(e),
        }
    }
}

impl From<sqlx::migrate::MigrateError> for StoreError {
    fn from(e: sqlx::migrate::MigrateError) -> Self {
        StoreError::Migration(e)
    }
}

pub type StoreResult<T> = Result<T, StoreError>;

/// SQLite's page size for a new store (an existing one keeps its own): a
/// bulk import allocates, spills and checkpoints a quarter of the pages the
/// default 4 KiB takes, and each page allocation's probe of the WAL's index
/// (which grows with the import) is made a quarter as often.
const PAGE_BYTES: u32 = 16384;

/// The WAL file's size once it starts over (bytes): about what the automatic
/// checkpoints let it reach (1,000 pages: 16 MB in a new store, 4 MB in one
/// of 4 KiB pages), so only bulk work cuts it.
const WAL_LIMIT_BYTES: u64 = 16 * 1024 * 1024;

#[derive(Clone)]
pub struct Store {
    read: SqlitePool,
    write: SqlitePool,
    /// Handles of the same file for the small reads lookups make inline.
    points: Arc<PointReaders>,
    /// How to open the file for a checkpoint of its own (`None`: in memory).
    checkpointer: Option<SqliteConnectOptions>,
    /// Whether the R*Tree lacks rows an import left to be filled in (`space`).
    space: Arc<Space>,
}

impl Store {
    /// Open (creating if missing) the database at `url` and apply the
    /// migrations of `migrations/`.
    pub async fn open(url: &str) -> StoreResult<Store> {
        if !url.starts_with("sqlite:") {
            return Err(StoreError::Url {
                url: url.into(),
                message: "only SQLite is supported: give sqlite://PATH (created if missing)".into(),
            });
        }
        // sqlx names an in-memory database by a URI it alone can open.
        let in_memory = url.contains(":memory:") || url.contains("mode=memory");
        let options = SqliteConnectOptions::from_str(url)
            .map_err(|e| StoreError::Url {
                url: url.into(),
                message: e.to_string(),
            })?
            .create_if_missing(true)
            .journal_mode(SqliteJournalMode::Wal)
            // Durable at WAL checkpoints; a crash loses at most the last
            // transactions, never consistency.
            .synchronous(SqliteSynchronous::Normal)
            .foreign_keys(true)
            .page_size(PAGE_BYTES)
            // A belt to the single writer's braces: another process (a backup
            // tool) holding the lock briefly makes us wait, not fail.
            .busy_timeout(Duration::from_secs(30))
            // A bulk import's WAL (gigabytes at a million maneuvers) is cut
            // back to this once it starts over, instead of holding its disk
            // space until the next truncating checkpoint (the shutdown's).
            .pragma("journal_size_limit", WAL_LIMIT_BYTES.to_string());
        let path = (!in_memory).then(|| options.get_filename().to_path_buf());
        // No ping before each acquire (sqlx's default): a SQLite connection
        // is a file handle in this process, not a socket that may have died,
        // and the ping is a round trip to its worker thread on every query.
        let write = SqlitePoolOptions::new()
            .test_before_acquire(false)
            .max_connections(1)
            .connect_with(options.clone())
            .await?;
        sqlx::migrate!("../migrations").run(&write).await?;
        let read = SqlitePoolOptions::new()
            .test_before_acquire(false)
            .max_connections(8)
            .connect_with(options.clone().read_only(true))
            .await?;
        let store = Store {
            read,
            write,
            checkpointer: path.is_some().then_some(options),
            points: Arc::new(PointReaders::new(path)),
            space: Arc::default(),
        };
        if store.space_rows_missing().await? {
            store.space.rows_will_be_missing(0);
            store.fill_space_in_background();
        }
        Ok(store)
    }

    /// Flush the WAL into the main file (on shutdown, so the file alone is the library).
    pub async fn checkpoint(&self) -> StoreResult<()> {
        sqlx::query("PRAGMA wal_checkpoint(TRUNCATE)")
            .execute(&self.write)
            .await?;
        Ok(())
    }

    /// Labels and primitives of a few ids (at most [`INLINE_IDS`]) read on
    /// this thread at once, or `None`: read them with [`Store::labels`] and
    /// [`Store::primitives`] (see `point_reads`).
    pub fn details_now(&self, labels: &[i64], primitives: &[i64]) -> Option<PointRows> {
        self.points.read(labels, primitives)
    }

    pub async fn close(&self) {
        self.points.close();
        self.read.close().await;
        self.write.close().await;
    }
}

#[cfg(test)]
mod tests;
