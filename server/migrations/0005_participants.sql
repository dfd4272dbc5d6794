-- Participants from crowd platforms: the platform's ids from the study link. One annotator per
-- external id per campaign (NULLs, annotators without one, are distinct in both databases).
ALTER TABLE annotators ADD COLUMN external_id TEXT;
ALTER TABLE annotators ADD COLUMN study_id TEXT;
ALTER TABLE annotators ADD COLUMN session_id TEXT;
CREATE UNIQUE INDEX annotators_by_external_id ON annotators (campaign_id, external_id);
