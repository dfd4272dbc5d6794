-- SceneRisk annotation schema for SQLite and PostgreSQL. Times are milliseconds since the Unix epoch.
-- {{ID_PRIMARY_KEY}} is replaced per database by `db::migrate`.
CREATE TABLE campaigns (
    id {{ID_PRIMARY_KEY}},
    name TEXT NOT NULL,
    instructions TEXT NOT NULL,
    overlap BIGINT NOT NULL CHECK (overlap BETWEEN 1 AND 50),
    gold_rate DOUBLE PRECISION NOT NULL CHECK (gold_rate >= 0 AND gold_rate <= 1),
    gold_pause_below DOUBLE PRECISION,
    label_rule TEXT NOT NULL,
    lease_seconds BIGINT NOT NULL CHECK (lease_seconds > 0),
    model_file TEXT,
    created_at BIGINT NOT NULL
);

CREATE TABLE annotators (
    id {{ID_PRIMARY_KEY}},
    campaign_id BIGINT NOT NULL REFERENCES campaigns (id),
    name TEXT NOT NULL,
    seed BIGINT NOT NULL,
    paused BIGINT NOT NULL DEFAULT 0,
    created_at BIGINT NOT NULL
);

-- Bearer tokens, stored as SHA-256 hex; role 'admin' or 'annotator'.
CREATE TABLE tokens (
    hash TEXT PRIMARY KEY,
    role TEXT NOT NULL CHECK (role IN ('admin', 'annotator')),
    annotator_id BIGINT REFERENCES annotators (id),
    created_at BIGINT NOT NULL
);

CREATE TABLE invites (
    hash TEXT PRIMARY KEY,
    campaign_id BIGINT NOT NULL REFERENCES campaigns (id),
    uses BIGINT NOT NULL DEFAULT 0,
    max_uses BIGINT,
    created_at BIGINT NOT NULL
);

CREATE TABLE clips (
    campaign_id BIGINT NOT NULL REFERENCES campaigns (id),
    clip_id TEXT NOT NULL,
    clip_json TEXT NOT NULL,
    -- The clip as annotators see it: no label, ratings, risk score or metrics.
    public_json TEXT NOT NULL,
    media_url TEXT,
    gold_value BIGINT CHECK (gold_value BETWEEN -2 AND 2),
    gold_tolerance BIGINT CHECK (gold_tolerance >= 0),
    prediction_json TEXT,
    imported_at BIGINT NOT NULL,
    PRIMARY KEY (campaign_id, clip_id)
);

-- One row per clip handed to an annotator; the lease runs until expires_at.
CREATE TABLE assignments (
    annotator_id BIGINT NOT NULL REFERENCES annotators (id),
    campaign_id BIGINT NOT NULL,
    clip_id TEXT NOT NULL,
    seq BIGINT NOT NULL,
    issued_at BIGINT NOT NULL,
    expires_at BIGINT NOT NULL,
    completed_at BIGINT,
    PRIMARY KEY (annotator_id, campaign_id, clip_id),
    FOREIGN KEY (campaign_id, clip_id) REFERENCES clips (campaign_id, clip_id)
);
CREATE INDEX assignments_by_clip ON assignments (campaign_id, clip_id);

-- Ratings are never updated: a correction is a new row whose `supersedes` names the old one.
CREATE TABLE ratings (
    id {{ID_PRIMARY_KEY}},
    submission_id TEXT NOT NULL UNIQUE,
    annotator_id BIGINT NOT NULL REFERENCES annotators (id),
    campaign_id BIGINT NOT NULL,
    clip_id TEXT NOT NULL,
    phase TEXT NOT NULL CHECK (phase IN ('blind', 'revealed')),
    value BIGINT NOT NULL CHECK (value BETWEEN -2 AND 2),
    prediction_visible BIGINT NOT NULL CHECK (prediction_visible IN (0, 1)),
    explains_risk BIGINT CHECK (explains_risk IN (0, 1)),
    time_on_task_ms BIGINT,
    supersedes BIGINT UNIQUE REFERENCES ratings (id),
    received_at BIGINT NOT NULL,
    FOREIGN KEY (campaign_id, clip_id) REFERENCES clips (campaign_id, clip_id)
);
CREATE UNIQUE INDEX one_original_rating ON ratings (annotator_id, campaign_id, clip_id, phase) WHERE supersedes IS NULL;
CREATE INDEX ratings_by_campaign ON ratings (campaign_id, clip_id);
