-- The reveal's answer to "does the ringed vehicle explain the risk?", stored the moment it is
-- given (a changed answer is a new row; the latest counts); how long a clip played before its
-- rating; campaigns that ask for one full play before the rating buttons unlock.
CREATE TABLE answers (
    id {{ID_PRIMARY_KEY}},
    submission_id TEXT NOT NULL UNIQUE,
    annotator_id BIGINT NOT NULL REFERENCES annotators (id),
    campaign_id BIGINT NOT NULL,
    clip_id TEXT NOT NULL,
    explains_risk BIGINT NOT NULL CHECK (explains_risk IN (0, 1)),
    received_at BIGINT NOT NULL,
    FOREIGN KEY (campaign_id, clip_id) REFERENCES clips (campaign_id, clip_id)
);
CREATE INDEX answers_by_clip ON answers (campaign_id, clip_id, annotator_id);
ALTER TABLE ratings ADD COLUMN watched_ms BIGINT;
ALTER TABLE campaigns ADD COLUMN require_full_play BIGINT NOT NULL DEFAULT 0;
