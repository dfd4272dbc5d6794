-- Attention checks: gold clips the owner marks as such (obvious answers crowd platforms accept as
-- checks), scored apart from gold accuracy; failing a campaign's limit of them pauses a participant.
ALTER TABLE clips ADD COLUMN attention BIGINT NOT NULL DEFAULT 0;
ALTER TABLE campaigns ADD COLUMN attention_fail_limit BIGINT;
