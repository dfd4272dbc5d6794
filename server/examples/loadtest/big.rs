//! The load test's big campaign (`--big-campaign`), seeded straight into the database before the
//! server loads the campaign: [`BIG_CLIPS`] clips (`big-00000`…, copies of the sample clip) and
//! [`BIG_ANNOTATORS`] annotators with [`BIG_RATINGS_EACH`] completed blind ratings each, exactly
//! [`BIG_OVERLAP`] per clip, so the big clips are full and no live annotator is given one.
//! Multi-row INSERTs of at most [`CHUNK_ROWS`] rows in one transaction, `$1`-style placeholders
//! (SQLite and PostgreSQL).

use std::collections::HashMap;
use std::fmt;
use std::time::Instant;

use scenerisk_server::db::{Db, now_ms};
use sqlx::Row;

/// The overlap k the big campaign is seeded for: every big clip gets exactly this many ratings.
pub const BIG_OVERLAP: usize = 5;
const BIG_CLIPS: usize = 3_000;
const BIG_ANNOTATORS: usize = 1_500;
const BIG_RATINGS_EACH: usize = 10;
/// Most rows in one multi-row INSERT.
const CHUNK_ROWS: usize = 500;

/// What the big campaign's seeding wrote.
pub struct Seeded {
    ratings: usize,
    seconds: f64,
}

impl fmt::Display for Seeded {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "big campaign: seeded {BIG_CLIPS} clips (big-00000…), {BIG_ANNOTATORS} annotators and {} completed blind \
             ratings ({BIG_OVERLAP} per clip) in {:.2} s",
            self.ratings, self.seconds
        )
    }
}

/// One value of a multi-row INSERT.
enum Cell {
    Int(i64),
    Text(String),
    Null,
}

/// Inserts `rows` after `head` (`INSERT INTO t (columns)`), [`CHUNK_ROWS`] rows a statement.
async fn insert(
    tx: &mut sqlx::Transaction<'static, sqlx::Any>,
    head: &str,
    rows: &[Vec<Cell>],
) -> Result<(), sqlx::Error> {
    for chunk in rows.chunks(CHUNK_ROWS) {
        let mut sql = format!("{head} VALUES ");
        let mut n = 0;
        for (i, row) in chunk.iter().enumerate() {
            sql.push_str(if i == 0 { "(" } else { ", (" });
            for (j, cell) in row.iter().enumerate() {
                if j > 0 {
                    sql.push_str(", ");
                }
                if let Cell::Null = cell {
                    sql.push_str("NULL");
                } else {
                    n += 1;
                    sql.push_str(&format!("${n}"));
                }
            }
            sql.push(')');
        }
        let mut query = sqlx::query(&sql);
        for cell in chunk.iter().flatten() {
            query = match cell {
                Cell::Int(v) => query.bind(*v),
                Cell::Text(v) => query.bind(v.as_str()),
                Cell::Null => query,
            };
        }
        query.execute(&mut **tx).await?;
    }
    Ok(())
}

fn big_clip(c: usize) -> String {
    format!("big-{c:05}")
}

/// The `j`-th big clip annotator `a` rated.
fn big_rated_clip(a: usize, j: usize) -> usize {
    (a * 2 + j) % BIG_CLIPS
}

/// A deterministic rating in -2..=2: the clip's value, nudged by one for some annotators.
fn big_value(a: usize, c: usize) -> i64 {
    let base = (c * 7 % 5) as i64 - 2;
    let nudge = match (a * 31 + c * 17) % 6 {
        0 => 1,
        1 => -1,
        _ => 0,
    };
    (base + nudge).clamp(-2, 2)
}

/// Seeds campaign `id` with the big campaign in one transaction and bumps its `ledger_version`.
pub async fn seed_big_campaign(db: &Db, id: i64, sample: &str) -> Result<Seeded, String> {
    let mut per_clip = vec![0usize; BIG_CLIPS];
    for a in 0..BIG_ANNOTATORS {
        for j in 0..BIG_RATINGS_EACH {
            per_clip[big_rated_clip(a, j)] += 1;
        }
    }
    if per_clip.iter().any(|&n| n != BIG_OVERLAP) {
        return Err(format!(
            "the big campaign's plan does not give every clip {BIG_OVERLAP} ratings"
        ));
    }
    seed(db, id, sample)
        .await
        .map_err(|e| format!("seeding the big campaign: {e}"))
}

async fn seed(db: &Db, id: i64, sample: &str) -> Result<Seeded, sqlx::Error> {
    let started = Instant::now();
    let now = now_ms();
    let mut tx = db.pool.begin().await?;
    let clips: Vec<Vec<Cell>> = (0..BIG_CLIPS)
        .map(|c| {
            let line = sample.replacen("sample-0001", &big_clip(c), 1);
            vec![
                Cell::Int(id),
                Cell::Text(big_clip(c)),
                Cell::Text(line.clone()),
                Cell::Text(line),
                Cell::Null,
                Cell::Int(now),
            ]
        })
        .collect();
    let head = "INSERT INTO clips (campaign_id, clip_id, clip_json, public_json, media_url, imported_at)";
    insert(&mut tx, head, &clips).await?;
    drop(clips);
    let annotators: Vec<Vec<Cell>> = (0..BIG_ANNOTATORS)
        .map(|a| {
            vec![
                Cell::Int(id),
                Cell::Text(format!("big-annotator-{a:04}")),
                Cell::Int(0x5eed_0000 + a as i64),
                Cell::Int(now),
            ]
        })
        .collect();
    insert(
        &mut tx,
        "INSERT INTO annotators (campaign_id, name, seed, created_at)",
        &annotators,
    )
    .await?;
    let mut ids = HashMap::new();
    for row in sqlx::query("SELECT id, name FROM annotators WHERE campaign_id = $1 AND name LIKE 'big-annotator-%'")
        .bind(id)
        .fetch_all(&mut *tx)
        .await?
    {
        let name: String = row.try_get(1)?;
        if let Some(a) = name
            .strip_prefix("big-annotator-")
            .and_then(|n| n.parse::<usize>().ok())
        {
            ids.insert(a, row.try_get::<i64, _>(0)?);
        }
    }
    let (mut assignments, mut ratings) = (Vec::new(), Vec::new());
    for a in 0..BIG_ANNOTATORS {
        let annotator = *ids.get(&a).ok_or_else(|| sqlx::Error::RowNotFound)?;
        for j in 0..BIG_RATINGS_EACH {
            let c = big_rated_clip(a, j);
            let issued = now - 3_600_000 + (a * BIG_RATINGS_EACH + j) as i64;
            assignments.push(vec![
                Cell::Int(annotator),
                Cell::Int(id),
                Cell::Text(big_clip(c)),
                Cell::Int(j as i64),
                Cell::Int(issued),
                Cell::Int(issued + 600_000),
                Cell::Int(issued + 3_000),
            ]);
            ratings.push(vec![
                Cell::Text(uuid::Uuid::new_v4().hyphenated().to_string()),
                Cell::Int(annotator),
                Cell::Int(id),
                Cell::Text(big_clip(c)),
                Cell::Text("blind".into()),
                Cell::Int(big_value(a, c)),
                Cell::Int(0),
                Cell::Null,
                Cell::Int(3_000),
                Cell::Null,
                Cell::Int(issued + 3_000),
            ]);
        }
    }
    let head = "INSERT INTO assignments (annotator_id, campaign_id, clip_id, seq, issued_at, expires_at, completed_at)";
    insert(&mut tx, head, &assignments).await?;
    let head = "INSERT INTO ratings (submission_id, annotator_id, campaign_id, clip_id, phase, value, \
                prediction_visible, explains_risk, time_on_task_ms, supersedes, received_at)";
    insert(&mut tx, head, &ratings).await?;
    // Reports kept for the campaign and other servers' ledgers go stale.
    sqlx::query("UPDATE campaigns SET ledger_version = ledger_version + 1 WHERE id = $1")
        .bind(id)
        .execute(&mut *tx)
        .await?;
    tx.commit().await?;
    Ok(Seeded {
        ratings: ratings.len(),
        seconds: started.elapsed().as_secs_f64(),
    })
}
