-- Dynamic overlap: at least dynamic_min blind ratings per clip, at most `overlap` (the campaign's
-- k), stopping once the clip's label is settled with probability dynamic_confidence; NULL: fixed.
ALTER TABLE campaigns ADD COLUMN dynamic_min BIGINT;
ALTER TABLE campaigns ADD COLUMN dynamic_confidence DOUBLE PRECISION;
-- Model-aware order: clips whose stored model risk is nearest 0.5 are handed out first.
ALTER TABLE campaigns ADD COLUMN model_aware_order BIGINT NOT NULL DEFAULT 0;
