-- Many instances on one store (docs/cluster.md). Each running server announces
-- itself here every second with its public URL and load; a row whose lease has ended is a
-- dead (or stopped) instance. Sessions placement and the cluster-wide session list read it.
CREATE TABLE instances (
    id                  TEXT    PRIMARY KEY,
    -- public base URL (--advertise-url)
    url                 TEXT    NOT NULL,
    -- live sessions it runs
    sessions            INTEGER NOT NULL CHECK (sessions >= 0),
    lease_until_unix_ms BIGINT  NOT NULL,
    updated_at_unix_ms  BIGINT  NOT NULL
);
-- The session's tick counter at its last summary (the cluster-wide list shows it).
ALTER TABLE sessions ADD COLUMN tick BIGINT NOT NULL DEFAULT 0;
