//! The store against a real SQLite file: the schema's migrations on a
//! library written by an older server, ids never given twice, duplicates.

use super::{ImportBatch, ManeuverFilter, Store};
use crate::model::Range;
use sqlx::sqlite::{SqliteConnectOptions, SqlitePool, SqlitePoolOptions};
use std::str::FromStr;
use swoop_core::library::Library;

/// A library file with `n` maneuvers of 2 actions each, told apart (and
/// labelled) by entry speed.
fn library(n: usize, first_speed_mps: f64) -> Library {
    let p =
        r#"{"duration_s": 0.6, "roll_rad": [0.1, -0.2, 0.3], "pitch_rad": [-0.4, 0.2], "yaw_rate_radps": [0.0, 1.5]}"#;
    let maneuvers: Vec<String> = (0..n)
        .map(|i| {
            format!(
                r#"{{"label": "turn at {0}", "state": {{"entry_speed_mps": {0}, "shape_m": [[0, 0, 0], [0.5, 0, 0], [1, 0.2, 0], [1.2, 0.7, 0], [1.2, 1.2, 0.1]]}},
                  "nominal_duration_s": 1.1, "actions": [{{"primitive": {p}, "q": 0.8, "visits": 3}}, {{"primitive": {p}, "q": -2.5, "visits": 1}}]}}"#,
                first_speed_mps + i as f64
            )
        })
        .collect();
    let json = format!(
        r#"{{"format": "swoop-library", "version": 1, "maneuvers": [{}]}}"#,
        maneuvers.join(",")
    );
    Library::from_json(&json, "test").expect("a valid library")
}

fn url(dir: &tempfile::TempDir) -> String {
    format!("sqlite://{}", dir.path().join("swoop.db").display())
}

/// A store as a server of the first `migrations` schemas left it, on one
/// connection (`foreign_keys` as given), and its pool to reach behind it.
async fn store_at_schema(dir: &tempfile::TempDir, migrations: usize, foreign_keys: bool) -> (SqlitePool, Store) {
    let options = SqliteConnectOptions::from_str(&url(dir))
        .unwrap()
        .create_if_missing(true)
        .foreign_keys(foreign_keys);
    let pool = SqlitePoolOptions::new()
        .max_connections(1)
        .connect_with(options)
        .await
        .unwrap();
    let mut before = sqlx::migrate!("../migrations");
    before.migrations = before.migrations[..migrations].to_vec().into();
    before.run(&pool).await.unwrap();
    let store = Store {
        read: pool.clone(),
        write: pool.clone(),
        points: std::sync::Arc::new(super::PointReaders::new(None)),
        checkpointer: None,
        space: Default::default(),
    };
    (pool, store)
}

#[tokio::test]
async fn a_library_of_the_first_schema_is_migrated_whole_and_its_ids_are_not_reused() {
    let dir = tempfile::tempdir().unwrap();
    // A file as a server of the first schema left it: one maneuver, id 7.
    {
        // Foreign keys off only to renumber the rows below.
        let (pool, old) = store_at_schema(&dir, 1, false).await;
        old.import(&library(1, 2.0), false).await.unwrap();
        old.fill_space().await.unwrap();
        // The import's end turned them on, as a store opened has them.
        sqlx::query("PRAGMA foreign_keys = OFF").execute(&pool).await.unwrap();
        sqlx::query("UPDATE primitives SET maneuver_id = 7")
            .execute(&pool)
            .await
            .unwrap();
        sqlx::query("UPDATE maneuvers SET id = 7").execute(&pool).await.unwrap();
        sqlx::query("UPDATE maneuver_space SET id = 7")
            .execute(&pool)
            .await
            .unwrap();
        pool.close().await;
    }
    let store = Store::open(&url(&dir)).await.unwrap();
    let m = store.get_maneuver(7).await.unwrap().expect("the old maneuver survives");
    assert_eq!((m.label.as_str(), m.primitive_count), ("turn at 2", 2));
    let check: Vec<(String,)> = sqlx::query_as("PRAGMA foreign_key_check")
        .fetch_all(&store.read)
        .await
        .unwrap();
    assert!(check.is_empty(), "{check:?}");

    // Replaced by an empty library, then filled again: the new ids are above
    // every earlier one, for maneuvers and primitives alike.
    let old_primitives: Vec<i64> = sqlx::query_scalar("SELECT id FROM primitives")
        .fetch_all(&store.read)
        .await
        .unwrap();
    store.import(&Library::default(), true).await.unwrap();
    let again = store.import(&library(2, 2.0), false).await.unwrap();
    assert!(again.ids.iter().all(|&id| id > 7), "{:?}", again.ids);
    let max_old = old_primitives.iter().max().copied().unwrap();
    for m in &again.stored {
        assert!(m.actions.iter().all(|a| a.primitive_id > max_old));
    }
    store.close().await;
}

/// The rebuild that moved the job items' uniqueness to a partial index
/// (migration 5) keeps every maneuver, its primitives and the id sequence:
/// ids freed by a replace before it are not given again after it, and a job
/// item is still stored once.
#[tokio::test]
async fn the_job_items_index_rebuild_keeps_rows_and_the_id_sequence() {
    let dir = tempfile::tempdir().unwrap();
    {
        let (pool, old) = store_at_schema(&dir, 4, true).await;
        // Ids 1–5 given, then freed by a replace; 6 and 7 held.
        old.import(&library(5, 1.0), false).await.unwrap();
        old.import(&library(2, 9.0), true).await.unwrap();
        pool.close().await;
    }
    {
        let store = Store::open(&url(&dir)).await.unwrap();
        let held: Vec<i64> = sqlx::query_scalar("SELECT id FROM maneuvers ORDER BY id")
            .fetch_all(&store.read)
            .await
            .unwrap();
        assert_eq!(held, vec![6, 7]);
        let primitives: i64 = sqlx::query_scalar("SELECT count(*) FROM primitives WHERE maneuver_id IN (6, 7)")
            .fetch_one(&store.read)
            .await
            .unwrap();
        assert_eq!(
            primitives,
            library(2, 9.0)
                .maneuvers
                .iter()
                .map(|m| m.actions.len() as i64)
                .sum::<i64>()
        );
        store.close().await;
    }
    // The same from an empty library whose sequence is all that is left.
    let dir = tempfile::tempdir().unwrap();
    {
        let (pool, old) = store_at_schema(&dir, 4, true).await;
        old.import(&library(7, 1.0), false).await.unwrap();
        old.import(&Library::default(), true).await.unwrap();
        pool.close().await;
    }
    let store = Store::open(&url(&dir)).await.unwrap();
    let check: Vec<(String,)> = sqlx::query_as("PRAGMA foreign_key_check")
        .fetch_all(&store.read)
        .await
        .unwrap();
    assert!(check.is_empty(), "{check:?}");
    let again = store.import(&library(1, 3.0), false).await.unwrap();
    assert_eq!(again.ids, vec![8]);
    let indexes: Vec<String> =
        sqlx::query_scalar("SELECT name FROM sqlite_master WHERE tbl_name = 'maneuvers' AND type = 'index'")
            .fetch_all(&store.read)
            .await
            .unwrap();
    assert!(
        !indexes.iter().any(|n| n.starts_with("sqlite_autoindex")),
        "{indexes:?}"
    );
    assert!(indexes.iter().any(|n| n == "maneuvers_by_job_item"), "{indexes:?}");
    store.close().await;
}

#[tokio::test]
async fn an_import_skips_states_already_stored_and_says_which() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(&url(&dir)).await.unwrap();
    let first = store.import(&library(3, 1.0), false).await.unwrap();
    assert_eq!((first.stored.len(), first.duplicates.len()), (3, 0));

    // Speeds 2, 3 are stored already, 4 is new; the file repeats 4 (a
    // file's own repeats are its content, stored as they are).
    let mut next = library(3, 2.0);
    next.maneuvers.push(next.maneuvers[2].clone());
    let second = store.import(&next, false).await.unwrap();
    assert_eq!(second.stored.len(), 2);
    assert_eq!(second.duplicates, vec![0, 1]);
    let new_ids: Vec<i64> = second.stored.iter().map(|m| m.id).collect();
    assert_eq!(second.ids, [&first.ids[1..], &new_ids[..]].concat());
    assert_eq!(store.stats().await.unwrap().maneuvers, 5);

    // The same state under another label is another maneuver (two turns of
    // one course can share a state).
    let mut relabelled = library(1, 1.0);
    relabelled.maneuvers[0].label = "another turn".into();
    let third = store.import(&relabelled, false).await.unwrap();
    assert_eq!((third.stored.len(), third.duplicates.len()), (1, 0));

    // The same speed and turn angle with another shape is another state:
    // the index narrows by speed and angle, the shape itself decides.
    let mut reshaped = library(1, 1.0);
    reshaped.maneuvers[0].state.shape_m[1].y += 0.01;
    let fourth = store.import(&reshaped, false).await.unwrap();
    assert_eq!((fourth.stored.len(), fourth.duplicates.len()), (1, 0));
    let plan: Vec<(i64, i64, i64, String)> = sqlx::query_as(
        "EXPLAIN QUERY PLAN SELECT id FROM maneuvers WHERE entry_speed_mps = ?1 AND turn_angle_deg = ?5 \
         AND shape_m = ?2 AND label = ?3 AND id <= ?4 ORDER BY id LIMIT 1",
    )
    .fetch_all(&store.read)
    .await
    .unwrap();
    assert!(
        plan.iter().any(|r| r.3.contains("INDEX maneuvers_by_state")),
        "{plan:?}"
    );

    // With replace, the file is stored whole.
    let replaced = store.import(&next, true).await.unwrap();
    assert_eq!((replaced.stored.len(), replaced.duplicates.len()), (4, 0));
    store.close().await;
}

/// More maneuvers and primitives than one INSERT statement takes, over
/// several batches: ids in file order, actions by ordinal, and the paged
/// export (pages smaller than the library) gives back the same file.
#[tokio::test]
async fn batched_imports_and_paged_exports_keep_every_row_in_order() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(&url(&dir)).await.unwrap();
    let lib = library(700, 0.5);
    let mut tx = store.begin_import(false).await.unwrap();
    let mut ids = Vec::new();
    for part in lib.maneuvers.chunks(300) {
        let w = tx.write(super::ImportBatch::new(part.to_vec())).await.unwrap();
        assert!(w.duplicates.is_empty());
        for (m, stored) in part.iter().zip(&w.stored) {
            assert_eq!((&stored.label, stored.actions.len()), (&m.label, m.actions.len()));
        }
        ids.extend(w.ids);
    }
    tx.commit().await.unwrap();
    assert!(ids.windows(2).all(|w| w[0] < w[1]), "ids follow the file");
    // The import gives its ids itself: the tables' sequences stand at its
    // last ones, so no later insert (a job's, by AUTOINCREMENT) reuses them.
    let sequences: Vec<(String, i64)> = sqlx::query_as("SELECT name, seq FROM sqlite_sequence ORDER BY name")
        .fetch_all(&store.read)
        .await
        .unwrap();
    let last_primitive: i64 = sqlx::query_scalar("SELECT max(id) FROM primitives")
        .fetch_one(&store.read)
        .await
        .unwrap();
    assert_eq!(
        sequences,
        vec![
            ("maneuvers".to_string(), ids[ids.len() - 1]),
            ("primitives".to_string(), last_primitive)
        ]
    );
    assert_eq!(last_primitive, 2 * 700, "primitive ids follow one another");
    let all = store.load_all().await.unwrap();
    assert_eq!(all.iter().map(|m| m.id).collect::<Vec<_>>(), ids);
    for (m, want) in all.iter().zip(&lib.maneuvers) {
        assert_eq!(m.state, want.state);
        assert_eq!(m.actions.iter().map(|a| a.q).collect::<Vec<_>>(), vec![0.8, -2.5]);
        assert!(m.actions[0].primitive_id < m.actions[1].primitive_id);
    }

    let (pages_tx, mut pages_rx) = tokio::sync::mpsc::channel(2);
    let reader = store.clone();
    tokio::spawn(async move { reader.export_pages(64, pages_tx).await });
    let mut exported = Vec::new();
    let mut pages = 0;
    while let Some(page) = pages_rx.recv().await {
        exported.extend(page.unwrap());
        pages += 1;
    }
    assert_eq!(pages, 700usize.div_ceil(64));
    assert_eq!(Library { maneuvers: exported }.to_json(), lib.to_json());

    // A second import of the same file finds every maneuver already held.
    let again = store.import(&lib, false).await.unwrap();
    assert_eq!((again.stored.len(), again.duplicates.len()), (0, 700));
    assert_eq!(again.ids, ids);
}

#[tokio::test]
async fn the_index_load_reads_every_action_in_ordinal_order_and_names_a_corrupt_column() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(&url(&dir)).await.unwrap();
    store.import(&library(3, 1.0), false).await.unwrap();
    let loaded = store.load_for_index().await.unwrap();
    let speeds: Vec<f64> = loaded.maneuvers().iter().map(|m| m.state.entry_speed_mps).collect();
    assert_eq!(speeds, [1.0, 2.0, 3.0]);
    assert!(loaded.maneuvers().windows(2).all(|w| w[0].id < w[1].id));
    assert_eq!(loaded.action_count(), 6);
    for (i, m) in loaded.maneuvers().iter().enumerate() {
        let qs: Vec<f64> = loaded.actions(i).iter().map(|a| a.q).collect();
        assert_eq!(qs, [0.8, -2.5], "maneuver {}", m.id);
        assert_eq!(m.state.shape_m[4].z, 0.1);
        assert_eq!(m.nominal_duration_s, 1.1);
    }
    // An action given to the first maneuver after the others were written
    // (table order is then not ordinal order), and one with a lower ordinal
    // written last: the load still gives each maneuver's actions by ordinal.
    let first = loaded.maneuvers()[0].id;
    for (ordinal, q) in [(5, 0.25), (-1, 0.5)] {
        sqlx::query(
            "INSERT INTO primitives (maneuver_id, ordinal, duration_s, roll_rad, pitch_rad, yaw_rate_radps, q, visits) \
             VALUES (?, ?, 0.5, '[0.0, 0.1]', '[0.0, 0.1]', '[0.0, 0.1]', ?, 1)",
        )
        .bind(first)
        .bind(ordinal)
        .bind(q)
        .execute(&store.write)
        .await
        .unwrap();
    }
    let again = store.load_for_index().await.unwrap();
    let qs: Vec<f64> = again.actions(0).iter().map(|a| a.q).collect();
    assert_eq!(qs, [0.5, 0.8, -2.5, 0.25]);
    assert_eq!((again.actions(1).len(), again.actions(2).len()), (2, 2));

    for (corrupt, named) in [
        (
            "UPDATE maneuvers SET entry_speed_mps = 'fast' WHERE id = ?",
            "maneuvers.entry_speed_mps",
        ),
        (
            "UPDATE maneuvers SET shape_m = '[[0, 0, 0]]' WHERE id = ?",
            "maneuver shape has 1 points",
        ),
        ("UPDATE primitives SET q = 'high' WHERE maneuver_id = ?", "primitives.q"),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&url(&dir)).await.unwrap();
        store.import(&library(2, 1.0), false).await.unwrap();
        let id = store.load_for_index().await.unwrap().maneuvers()[1].id;
        // Values of the wrong kind, as a file some other tool damaged holds them.
        sqlx::query(corrupt)
            .bind(id)
            .execute(&store.write)
            .await
            .unwrap_or_else(|e| panic!("{corrupt}: {e}"));
        // Again and again (more often than the pool has connections): the
        // failed read ended its transaction, or the next BEGIN would fail.
        for _ in 0..10 {
            let error = store.load_for_index().await.expect_err(corrupt).to_string();
            assert!(error.contains(named), "{corrupt}: {error}");
        }
    }
}

/// A lookup's labels and primitives read inline are the rows the pool
/// reads (an id not stored is absent from both); what the inline read does
/// not take — too many ids, a closed store — it leaves to the pool.
#[tokio::test]
async fn inline_point_reads_give_the_pools_rows_or_leave_the_read_to_it() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(&url(&dir)).await.unwrap();
    let imported = store.import(&library(40, 1.0), false).await.unwrap();
    let missing = imported.ids.iter().max().unwrap() + 1_000;
    let maneuvers = vec![imported.ids[0], imported.ids[7], missing];
    let primitives: Vec<i64> = imported.stored[3..5]
        .iter()
        .flat_map(|m| m.actions.iter().map(|a| a.primitive_id))
        .chain([missing])
        .collect();

    let (labels, read) = store
        .details_now(&maneuvers, &primitives)
        .expect("a few ids are read inline");
    assert_eq!(labels, store.labels(&maneuvers).await.unwrap());
    assert_eq!(labels.len(), 2);
    let pooled = store.primitives(&primitives).await.unwrap();
    assert_eq!(read.len(), 4);
    assert_eq!(read, pooled);

    // Again on the same handle and its kept statements, other ids.
    let (later, read_later) = store
        .details_now(&maneuvers[1..], &primitives[..1])
        .expect("read inline again");
    assert_eq!(later, labels[1..]);
    assert_eq!(read_later, read[..1]);

    assert!(
        store.details_now(&imported.ids, &[]).is_none(),
        "40 ids are more than an answer names"
    );
    store.close().await;
    assert!(
        store.details_now(&maneuvers, &[]).is_none(),
        "a closed store reads nothing inline"
    );
}

/// An import's commit leaves its WAL to the checkpoint `end_import`
/// starts, which copies it into the database file; checkpoints on commit
/// come back after it.
#[tokio::test]
async fn an_imports_wal_is_checkpointed_after_its_commit_not_in_it() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(&url(&dir)).await.unwrap();
    let file_bytes = || std::fs::metadata(dir.path().join("swoop.db")).unwrap().len();
    let before = file_bytes();
    let mut tx = store.begin_import(false).await.unwrap();
    // Well over the 1,000 WAL pages after which a commit would checkpoint.
    tx.write(ImportBatch::new(library(15_000, 1.0).maneuvers))
        .await
        .unwrap();
    tx.commit().await.unwrap();
    assert_eq!(file_bytes(), before, "the commit copied its WAL into the file");
    let checkpoint = store.end_import().await.unwrap().expect("a store in a file");
    checkpoint.await.unwrap();
    assert!(file_bytes() > before + 5_000_000, "{before} → {} bytes", file_bytes());
    let pages: i64 = sqlx::query_scalar("PRAGMA wal_autocheckpoint")
        .fetch_one(&store.write)
        .await
        .unwrap();
    assert_eq!(pages, 1000);
    assert_eq!(store.load_for_index().await.unwrap().len(), 15_000);
}

/// Rows of the state space's R*Tree.
async fn space_rows(store: &Store) -> i64 {
    sqlx::query_scalar("SELECT count(*) FROM maneuver_space")
        .fetch_one(&store.read)
        .await
        .unwrap()
}

/// The ids a speed range lists, in pages of 7 (the keyset paging the API does).
async fn listed(store: &Store, speed: Range) -> Vec<i64> {
    let filter = ManeuverFilter {
        entry_speed_mps: speed,
        ..ManeuverFilter::default()
    };
    let mut ids = Vec::new();
    loop {
        let page = store
            .list_maneuvers(&filter, ids.last().copied().unwrap_or(0), 7)
            .await
            .unwrap();
        if page.is_empty() {
            return ids;
        }
        ids.extend(page.iter().map(|m| m.id));
    }
}

/// After a fill: nothing pending, `rows` R*Tree rows, and `speed` lists `expected`.
async fn assert_filled(store: &Store, rows: i64, speed: Range, expected: &[i64]) {
    assert!(!store.space_pending());
    assert_eq!(space_rows(store).await, rows);
    assert_eq!(listed(store, speed).await, expected);
}

/// An import leaves its R*Tree rows to a filler after its commit; a list
/// with ranges is exact while rows are missing (the stored columns alone)
/// and after (the R*Tree again), and a start finds rows a stop left missing.
#[tokio::test]
async fn the_state_spaces_rows_are_filled_in_after_an_import_and_lists_are_exact_meanwhile() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(&url(&dir)).await.unwrap();
    // Speeds 1..=40: the range 10.5..=20 holds the maneuvers of speeds 11..=20.
    let imported = store.import(&library(40, 1.0), false).await.unwrap();
    let speed = Range {
        min: Some(10.5),
        max: Some(20.0),
    };
    let expected: Vec<i64> = imported.ids[10..20].to_vec();
    // Whether or not the filler has run yet, the list is the same.
    assert_eq!(listed(&store, speed).await, expected);
    store.fill_space().await.unwrap();
    assert_filled(&store, 40, speed, &expected).await;

    // Rows missing (as a stop during the fill leaves them): the list does
    // without the R*Tree until they are back.
    sqlx::query("DELETE FROM maneuver_space WHERE id % 2 = 0")
        .execute(&store.write)
        .await
        .unwrap();
    store.space.rows_will_be_missing(0);
    assert_eq!(
        listed(&store, speed).await,
        expected,
        "the scan lists what the R*Tree lacks"
    );
    assert_eq!(store.fill_space().await.unwrap(), 20);
    assert_filled(&store, 40, speed, &expected).await;

    // A start over a store whose rows went missing fills them in.
    sqlx::query("DELETE FROM maneuver_space WHERE id > 25")
        .execute(&store.write)
        .await
        .unwrap();
    store.close().await;
    let store = Store::open(&url(&dir)).await.unwrap();
    assert_eq!(listed(&store, speed).await, expected);
    // After the start's own filler (one at a time): nothing left to do.
    store.fill_space().await.unwrap();
    assert_filled(&store, 40, speed, &expected).await;

    // An import into a library that holds maneuvers: its rows too.
    let more = store.import(&library(5, 100.0), false).await.unwrap();
    let high = Range {
        min: Some(99.0),
        max: None,
    };
    assert_eq!(listed(&store, high).await, more.ids);
    store.fill_space().await.unwrap();
    assert_filled(&store, 45, high, &more.ids).await;
}

/// After a bulk import the WAL file is cut back to its limit once it starts
/// over (a checkpoint done, then a write), instead of keeping its size.
#[tokio::test]
async fn a_bulk_imports_wal_is_cut_back_once_it_starts_over() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(&url(&dir)).await.unwrap();
    let wal_bytes = || std::fs::metadata(dir.path().join("swoop.db-wal")).map_or(0, |m| m.len());
    let mut tx = store.begin_import(false).await.unwrap();
    tx.write(ImportBatch::new(library(60_000, 1.0).maneuvers))
        .await
        .unwrap();
    tx.commit().await.unwrap();
    let grown = wal_bytes();
    assert!(grown > super::WAL_LIMIT_BYTES, "the import's WAL is {grown} bytes");
    store
        .end_import()
        .await
        .unwrap()
        .expect("a store in a file")
        .await
        .unwrap();
    store.fill_space().await.unwrap();
    // Whatever checkpoints the import and the fill started in the background
    // (the fill's is not awaited, and a checkpoint beside another one is
    // busy), one that copies every frame, then a write, which starts the WAL over.
    let mut copied_all = false;
    for _ in 0..500 {
        let (busy, frames, copied): (i64, i64, i64) = sqlx::query_as("PRAGMA wal_checkpoint(PASSIVE)")
            .fetch_one(&store.write)
            .await
            .unwrap();
        if busy == 0 && frames == copied {
            copied_all = true;
            break;
        }
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
    }
    assert!(copied_all, "no checkpoint copied every frame");
    store.import(&library(1, 100_000.0), false).await.unwrap();
    assert!(wal_bytes() <= super::WAL_LIMIT_BYTES, "{grown} → {} bytes", wal_bytes());
}
