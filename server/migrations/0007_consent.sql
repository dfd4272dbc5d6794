-- Consent: a campaign's consent text, which a participant accepts (stored with the time) before
-- the instructions or declines (the study ends; the platform's return URL, when set, is shown).
ALTER TABLE campaigns ADD COLUMN consent_text TEXT;
ALTER TABLE campaigns ADD COLUMN returned_url TEXT;
ALTER TABLE annotators ADD COLUMN consented_at BIGINT;
ALTER TABLE annotators ADD COLUMN declined_at BIGINT;
