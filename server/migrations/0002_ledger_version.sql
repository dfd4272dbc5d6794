-- Bumped by every transaction that changes a campaign's assignments, clips or annotators, so
-- servers sharing one PostgreSQL database know when their in-memory ledger is stale.
ALTER TABLE campaigns ADD COLUMN ledger_version BIGINT NOT NULL DEFAULT 0;
