-- Session summaries (docs/architecture.md §9), as migrations/sqlite/0002_sessions.sql: enough
-- to restart a session after a restart or on another instance, and which instance runs it.
-- No foreign key to guides: a summary may outlive its guide (the session restarts without it).
CREATE TABLE sessions (
    id                  TEXT             PRIMARY KEY,
    -- SHA-256 of the operator token, lowercase hex; never the token
    token_sha256        TEXT             NOT NULL CHECK (token_sha256 ~ '^[0-9a-f]{64}$'),
    clock               TEXT             NOT NULL CHECK (clock IN ('realtime', 'manual')),
    robot               TEXT             NOT NULL DEFAULT 'ur5e',
    scenario            TEXT,
    mode                TEXT             NOT NULL CHECK (mode IN ('free', 'guided', 'guided_translation', 'soft')),
    guide_id            BIGINT,
    guide_version       INTEGER          CHECK (guide_version >= 1),
    follow_latest       BOOLEAN          NOT NULL,
    -- joint positions (rad; m for prismatic joints)
    q                   DOUBLE PRECISION[] NOT NULL,
    -- controller gains, JSON (protocol::Gains); NULL: the defaults
    gains               TEXT,
    -- the instance that runs the session's loop, its public base URL, the end of its lease
    owner               TEXT,
    owner_url           TEXT,
    lease_until_unix_ms BIGINT,
    updated_at_unix_ms  BIGINT           NOT NULL
);
CREATE INDEX sessions_by_owner ON sessions(owner);
