-- The optional automatic redirect to the completion URL, this many seconds after the code shows.
ALTER TABLE campaigns ADD COLUMN completion_redirect_seconds BIGINT;
