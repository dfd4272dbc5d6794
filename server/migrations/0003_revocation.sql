-- Invite links and annotators' access can be revoked by the campaign owner; nothing is deleted
-- but the annotator's tokens (its ratings stay, and count).
ALTER TABLE invites ADD COLUMN revoked_at BIGINT;
ALTER TABLE annotators ADD COLUMN revoked_at BIGINT;
