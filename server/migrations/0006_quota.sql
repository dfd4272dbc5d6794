-- Crowd studies: blind ratings per participant, an optional time limit, the completion code and
-- the platform's completion URL, the message of a participant screened out by gold clips; when a
-- participant finished and when the code was first shown to them.
ALTER TABLE campaigns ADD COLUMN quota BIGINT;
ALTER TABLE campaigns ADD COLUMN time_limit_minutes BIGINT;
ALTER TABLE campaigns ADD COLUMN completion_code TEXT;
ALTER TABLE campaigns ADD COLUMN completion_url TEXT;
ALTER TABLE campaigns ADD COLUMN screened_out_message TEXT;
ALTER TABLE annotators ADD COLUMN completed_at BIGINT;
ALTER TABLE annotators ADD COLUMN code_shown_at BIGINT;
