-- vguide storage on Postgres, version 1 (docs/architecture.md §9): the same model as
-- migrations/sqlite/0001_init.sql. Guides are named; their versions are immutable rows.
CREATE TABLE guides (
    -- identities are never reused, like SQLite's AUTOINCREMENT
    id          BIGINT      GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
    name        TEXT        NOT NULL,
    created_at  TIMESTAMPTZ NOT NULL
);

CREATE TABLE guide_versions (
    guide_id            BIGINT           NOT NULL REFERENCES guides(id) ON DELETE CASCADE,
    version             INTEGER          NOT NULL CHECK (version >= 1),
    -- array of {position:[x,y,z], orientation:[w,x,y,z]}
    key_points          JSONB            NOT NULL,
    lever_arm_m         DOUBLE PRECISION NOT NULL CHECK (lever_arm_m > 0),
    parameterization    TEXT             NOT NULL CHECK (parameterization IN ('chord', 'arc_length')),
    s_max               DOUBLE PRECISION NOT NULL,
    created_at          TIMESTAMPTZ      NOT NULL,
    -- {kind: created|recorded|key_point_moved|key_point_inserted|key_point_deleted|refined|orientation_taught|reverted, ...}
    change              JSONB            NOT NULL,
    programming_time_s  DOUBLE PRECISION,
    PRIMARY KEY (guide_id, version)
);

-- Teaching recordings, finished or cancelled (paper Sec. 7.4).
CREATE TABLE recordings (
    id              BIGINT           GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
    session_id      TEXT             NOT NULL,
    kind            TEXT             NOT NULL CHECK (kind IN ('key_points', 'orientation', 'portion')),
    points          JSONB            NOT NULL,
    s               JSONB            NOT NULL,
    started_at_s    DOUBLE PRECISION,
    finished_at_s   DOUBLE PRECISION,
    outcome         TEXT             NOT NULL CHECK (outcome IN ('finished', 'cancelled')),
    guide_id        BIGINT           REFERENCES guides(id) ON DELETE SET NULL,
    guide_version   INTEGER,
    created_at      TIMESTAMPTZ      NOT NULL
);
CREATE INDEX recordings_by_guide ON recordings(guide_id);
