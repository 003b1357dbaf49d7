//! Bulk work straight through SQLite's C API, on a pooled connection held
//! locked for the whole of it: the index load at start, an import's rows
//! and an export's pages.
//!
//! Why: sqlx hands rows over one at a time from its connection's worker
//! thread — a channel message, a lock handover and allocations per row, and
//! for writes a copy of every bound value — which made loading the index
//! from a million maneuvers (3.5 M rows) take 10–16 s, when SQLite steps
//! through the same rows in under a second. Everything else stays on sqlx.
//!
//! Safety rests on sqlx's `LockedSqliteHandle`: while it lives, sqlx's worker
//! makes no call on the handle, so this module is its only user. The handle
//! is used from one thread at a time (the blocking thread that holds the
//! lock), statements are finalized before the lock is given back, and every
//! pointer the C API returns is read before the next call on its statement.

use super::{StoreError, StoreResult};
use libsqlite3_sys as ffi;
use sqlx::pool::PoolConnection;
use sqlx::Sqlite;
use std::cell::RefCell;
use std::ffi::{c_int, CStr, CString};
use std::marker::PhantomData;
use std::path::Path;
use std::ptr::NonNull;

/// Runs `read` on a connection of the pool, inside one read transaction
/// (so every query sees the same snapshot), on a blocking thread: it may
/// take seconds and must not hold a runtime worker. The connection and its
/// lock move into that thread, so a caller that stops waiting leaves them
/// with the read, never half-used.
pub(crate) async fn read_in_snapshot<T: Send + 'static>(
    conn: PoolConnection<Sqlite>,
    read: impl FnOnce(&Connection<'_>) -> StoreResult<T> + Send + 'static,
) -> StoreResult<T> {
    let (mut conn, done) = with_locked(conn, move |db| {
        db.exec(c"BEGIN")?;
        let out = read(db);
        // A failed read still ends its transaction.
        let end = db.exec(if out.is_ok() { c"COMMIT" } else { c"ROLLBACK" });
        Ok((out, end))
    })
    .await;
    // The lock or BEGIN failed: no transaction was opened.
    let (out, end) = done?;
    if end.is_err() {
        // Still inside its transaction: it must not go back to the pool.
        conn.close_on_drop();
    }
    let out = out?;
    end?;
    Ok(out)
}

/// Runs `work` on `conn`'s handle on a blocking thread and gives the
/// connection back with its result: `conn` is anything that is a sqlx
/// SQLite connection (a pooled one, an open transaction), so a caller can
/// keep it across calls. Work done inside a sqlx transaction is part of it.
pub(crate) async fn with_locked<C, T>(
    mut conn: C,
    work: impl FnOnce(&Connection<'_>) -> StoreResult<T> + Send + 'static,
) -> (C, StoreResult<T>)
where
    C: std::ops::DerefMut<Target = sqlx::SqliteConnection> + Send + 'static,
    T: Send + 'static,
{
    let runtime = tokio::runtime::Handle::current();
    let task = tokio::task::spawn_blocking(move || {
        let out = match runtime.block_on(conn.lock_handle()) {
            Ok(mut locked) => work(&Connection::of(&mut locked)),
            Err(e) => Err(e.into()),
        };
        (conn, out)
    });
    match task.await {
        Ok(done) => done,
        // The task panicked: the connection went with it, so nothing is
        // left to give back; callers treat this as the end of their work.
        Err(e) => std::panic::resume_unwind(e.into_panic()),
    }
}

/// A read-only handle opened here rather than by sqlx, for the inline
/// point reads (`point_reads`). Opened in SQLite's multi-thread mode, so it may move
/// between threads as long as one uses it at a time, which owning it (or
/// `&mut` to it) guarantees. No busy timeout: a read that would wait for a
/// lock fails at once, and its caller reads through sqlx instead.
pub(crate) struct OwnedConnection {
    db: NonNull<ffi::sqlite3>,
    /// Statements prepared once and kept ([`Connection::cached`]); one in
    /// use is out of the list until its `Rows` is dropped.
    cache: StatementCache,
}

type StatementCache = RefCell<Vec<(&'static CStr, NonNull<ffi::sqlite3_stmt>)>>;

// SAFETY: see the type's comment (multi-thread mode, one user at a time).
unsafe impl Send for OwnedConnection {}

impl OwnedConnection {
    /// Opens the existing database file at `path` for reading.
    pub fn open_read_only(path: &Path) -> StoreResult<Self> {
        use std::os::unix::ffi::OsStrExt;
        let name = CString::new(path.as_os_str().as_bytes())
            .map_err(|_| StoreError::Sqlite(format!("database path {} holds a NUL byte", path.display())))?;
        let mut db = std::ptr::null_mut();
        let flags = ffi::SQLITE_OPEN_READONLY | ffi::SQLITE_OPEN_NOMUTEX;
        // SAFETY: `name` is NUL-terminated; `db` receives a handle (even on
        // failure, when it is closed below); no VFS name.
        let rc = unsafe { ffi::sqlite3_open_v2(name.as_ptr(), &mut db, flags, std::ptr::null()) };
        let db = NonNull::new(db).ok_or_else(|| StoreError::Sqlite("SQLite could not allocate a handle".into()))?;
        let owned = OwnedConnection {
            db,
            cache: RefCell::new(Vec::new()),
        };
        if rc != ffi::SQLITE_OK {
            let sql = c"-- open";
            return Err(owned
                .connection()
                .check(rc, sql)
                .err()
                .unwrap_or_else(|| StoreError::Sqlite(format!("opening {} failed (code {rc})", path.display()))));
        }
        Ok(owned)
    }

    /// The handle, for queries; borrowed so that no statement outlives it.
    pub fn connection(&self) -> Connection<'_> {
        Connection {
            db: self.db,
            cache: Some(&self.cache),
            _locked: PhantomData,
        }
    }
}

impl Drop for OwnedConnection {
    fn drop(&mut self) {
        // SAFETY: ours, closed once, after its cached statements (no `Rows`
        // borrows the handle any more: they borrow `self`); every other
        // statement was finalized with the `Rows` that borrowed the connection.
        unsafe {
            for (_, stmt) in self.cache.get_mut().drain(..) {
                ffi::sqlite3_finalize(stmt.as_ptr());
            }
            ffi::sqlite3_close(self.db.as_ptr());
        }
    }
}

/// An open database handle, valid while the sqlx lock it came from is held
/// or the [`OwnedConnection`] it borrows lives.
pub(crate) struct Connection<'l> {
    db: NonNull<ffi::sqlite3>,
    /// An owned handle's kept statements; sqlx's handles keep none.
    cache: Option<&'l StatementCache>,
    _locked: PhantomData<&'l mut ()>,
}

impl<'l> Connection<'l> {
    /// The handle of a locked connection, usable while the lock is borrowed.
    fn of(locked: &'l mut sqlx::sqlite::LockedSqliteHandle<'_>) -> Self {
        Connection {
            db: locked.as_raw_handle(),
            cache: None,
            _locked: PhantomData,
        }
    }

    /// Runs SQL that returns no rows.
    pub fn exec(&self, sql: &CStr) -> StoreResult<()> {
        // SAFETY: the handle is open and ours (module comment); the SQL is a
        // NUL-terminated string; no callback, no error-message out-pointer.
        let rc = unsafe {
            ffi::sqlite3_exec(
                self.db.as_ptr(),
                sql.as_ptr(),
                None,
                std::ptr::null_mut(),
                std::ptr::null_mut(),
            )
        };
        self.check(rc, sql)
    }

    /// Prepares a statement: bind its parameters, then read its rows with
    /// [`Rows::next`] (a write has none); [`Rows::reset`] runs it again.
    pub fn query(&self, sql: &'static CStr) -> StoreResult<Rows<'_>> {
        let mut stmt = std::ptr::null_mut();
        // SAFETY: as in `exec`; `stmt` receives a statement we finalize on drop.
        let rc =
            unsafe { ffi::sqlite3_prepare_v2(self.db.as_ptr(), sql.as_ptr(), -1, &mut stmt, std::ptr::null_mut()) };
        self.check(rc, sql)?;
        let stmt = NonNull::new(stmt).ok_or_else(|| StoreError::Sqlite(format!("no statement in `{sql:?}`")))?;
        Ok(Rows {
            stmt,
            connection: self,
            sql,
            kept: false,
        })
    }

    /// [`Connection::query`], but on an owned handle the statement is
    /// prepared once and kept for the next call (reset, its binds cleared),
    /// so a query made on every lookup is not compiled every time.
    pub fn cached(&self, sql: &'static CStr) -> StoreResult<Rows<'_>> {
        let Some(cache) = self.cache else {
            return self.query(sql);
        };
        let kept = {
            let mut cache = cache.borrow_mut();
            let at = cache.iter().position(|(s, _)| *s == sql);
            at.map(|at| cache.swap_remove(at).1)
        };
        match kept {
            Some(stmt) => Ok(Rows {
                stmt,
                connection: self,
                sql,
                kept: true,
            }),
            None => {
                let mut rows = self.query(sql)?;
                rows.kept = true;
                Ok(rows)
            }
        }
    }

    fn check(&self, rc: c_int, sql: &CStr) -> StoreResult<()> {
        if rc == ffi::SQLITE_OK || rc == ffi::SQLITE_ROW || rc == ffi::SQLITE_DONE {
            return Ok(());
        }
        // SAFETY: the handle is open; the message is a NUL-terminated string
        // owned by SQLite, copied before any further call.
        let message = unsafe { CStr::from_ptr(ffi::sqlite3_errmsg(self.db.as_ptr())) };
        Err(StoreError::Sqlite(format!(
            "{} (code {rc}) in `{}`",
            message.to_string_lossy(),
            sql.to_string_lossy()
        )))
    }
}

/// A prepared statement: its binds, and its rows one at a time.
pub(crate) struct Rows<'c> {
    stmt: NonNull<ffi::sqlite3_stmt>,
    connection: &'c Connection<'c>,
    sql: &'static CStr,
    /// Goes back to the connection's kept statements when dropped (`cached`).
    kept: bool,
}

impl Rows<'_> {
    /// Binds parameter `at` (1-based) to an integer.
    pub fn bind_i64(&mut self, at: c_int, value: i64) -> StoreResult<()> {
        // SAFETY: the statement is live and not stepping (binds follow a reset).
        let rc = unsafe { ffi::sqlite3_bind_int64(self.stmt.as_ptr(), at, value) };
        self.connection.check(rc, self.sql)
    }

    /// Binds parameter `at` (1-based) to a double, stored as given (8 bytes).
    pub fn bind_f64(&mut self, at: c_int, value: f64) -> StoreResult<()> {
        // SAFETY: as in `bind_i64`.
        let rc = unsafe { ffi::sqlite3_bind_double(self.stmt.as_ptr(), at, value) };
        self.connection.check(rc, self.sql)
    }

    /// Binds parameter `at` (1-based) to text, which SQLite copies.
    pub fn bind_text(&mut self, at: c_int, value: &str) -> StoreResult<()> {
        let len = c_int::try_from(value.len())
            .map_err(|_| StoreError::Sqlite(format!("a text of {} bytes is too long to bind", value.len())))?;
        // SAFETY: as in `bind_i64`; the pointer and length describe `value`,
        // which SQLITE_TRANSIENT makes SQLite copy before this returns.
        let rc = unsafe {
            ffi::sqlite3_bind_text(
                self.stmt.as_ptr(),
                at,
                value.as_ptr().cast(),
                len,
                ffi::SQLITE_TRANSIENT(),
            )
        };
        self.connection.check(rc, self.sql)
    }

    /// Runs a statement that returns no rows to its end, then resets it
    /// for the next binds.
    pub fn execute(&mut self) -> StoreResult<()> {
        while self.next()?.is_some() {}
        self.reset()
    }

    /// Rewinds the statement so it can run again (its binds stay).
    pub fn reset(&mut self) -> StoreResult<()> {
        // SAFETY: the statement is live; no row of it is borrowed (`&mut self`).
        let rc = unsafe { ffi::sqlite3_reset(self.stmt.as_ptr()) };
        self.connection.check(rc, self.sql)
    }

    /// Steps to the next row: `Ok(None)` after the last.
    pub fn next(&mut self) -> StoreResult<Option<Row<'_>>> {
        // SAFETY: the statement is live until drop.
        let rc = unsafe { ffi::sqlite3_step(self.stmt.as_ptr()) };
        match rc {
            ffi::SQLITE_ROW => Ok(Some(Row { rows: self })),
            ffi::SQLITE_DONE => Ok(None),
            rc => self.connection.check(rc, self.sql).map(|()| None),
        }
    }
}

impl Drop for Rows<'_> {
    fn drop(&mut self) {
        if let (true, Some(cache)) = (self.kept, self.connection.cache) {
            // SAFETY: the statement is live; reset ends its read (so it holds
            // no lock while kept) and the binds are cleared for the next user.
            unsafe {
                ffi::sqlite3_reset(self.stmt.as_ptr());
                ffi::sqlite3_clear_bindings(self.stmt.as_ptr());
            }
            cache.borrow_mut().push((self.sql, self.stmt));
            return;
        }
        // SAFETY: finalized once, here; its result repeats the last step's error.
        unsafe {
            ffi::sqlite3_finalize(self.stmt.as_ptr());
        }
    }
}

/// The current row of [`Rows`]; columns by position, named for errors.
pub(crate) struct Row<'r> {
    rows: &'r Rows<'r>,
}

impl Row<'_> {
    fn kind(&self, column: c_int) -> c_int {
        // SAFETY: the statement stands on a row; an out-of-range column reads as NULL.
        unsafe { ffi::sqlite3_column_type(self.rows.stmt.as_ptr(), column) }
    }

    fn wrong(&self, column: c_int, name: &str, wanted: &str) -> StoreError {
        let found = match self.kind(column) {
            ffi::SQLITE_INTEGER => "an integer",
            ffi::SQLITE_FLOAT => "a real",
            ffi::SQLITE_TEXT => "text",
            ffi::SQLITE_BLOB => "a blob",
            _ => "NULL",
        };
        StoreError::Corrupt(format!("column `{name}` holds {found}, not {wanted}"))
    }

    pub fn i64(&self, column: c_int, name: &str) -> StoreResult<i64> {
        if self.kind(column) != ffi::SQLITE_INTEGER {
            return Err(self.wrong(column, name, "an integer"));
        }
        // SAFETY: as in `kind`.
        Ok(unsafe { ffi::sqlite3_column_int64(self.rows.stmt.as_ptr(), column) })
    }

    /// A number: reals as stored, integers converted (as sqlx reads them).
    pub fn f64(&self, column: c_int, name: &str) -> StoreResult<f64> {
        match self.kind(column) {
            // SAFETY: as in `kind`.
            ffi::SQLITE_FLOAT | ffi::SQLITE_INTEGER => {
                Ok(unsafe { ffi::sqlite3_column_double(self.rows.stmt.as_ptr(), column) })
            }
            _ => Err(self.wrong(column, name, "a number")),
        }
    }

    /// Text, as bytes (valid until the next step).
    pub fn text(&self, column: c_int, name: &str) -> StoreResult<&[u8]> {
        if self.kind(column) != ffi::SQLITE_TEXT {
            return Err(self.wrong(column, name, "text"));
        }
        let stmt = self.rows.stmt.as_ptr();
        // SAFETY: a TEXT column: `sqlite3_column_text` then `_bytes` (the
        // order SQLite documents) give a buffer of that length, valid until
        // the statement steps again, which the borrow of `rows` prevents.
        unsafe {
            let text = ffi::sqlite3_column_text(stmt, column);
            let len = ffi::sqlite3_column_bytes(stmt, column);
            if text.is_null() {
                return Ok(&[]);
            }
            Ok(std::slice::from_raw_parts(text, len.max(0) as usize))
        }
    }
}
