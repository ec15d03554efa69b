-- vguide storage, version 1. Guides are named; their versions are immutable rows.
CREATE TABLE guides (
    id          INTEGER PRIMARY KEY AUTOINCREMENT,
    name        TEXT    NOT NULL,
    created_at  TEXT    NOT NULL
);

CREATE TABLE guide_versions (
    guide_id            INTEGER NOT NULL REFERENCES guides(id) ON DELETE CASCADE,
    version             INTEGER NOT NULL CHECK (version >= 1),
    -- JSON array of {position:[x,y,z], orientation:[w,x,y,z]}
    key_points          TEXT    NOT NULL,
    lever_arm_m         REAL    NOT NULL CHECK (lever_arm_m > 0),
    parameterization    TEXT    NOT NULL CHECK (parameterization IN ('chord', 'arc_length')),
    s_max               REAL    NOT NULL,
    created_at          TEXT    NOT NULL,
    -- JSON {kind: created|recorded|key_point_moved|key_point_inserted|key_point_deleted|refined|orientation_taught|reverted, ...}
    change              TEXT    NOT NULL,
    programming_time_s  REAL,
    PRIMARY KEY (guide_id, version)
);

-- Teaching recordings, finished or cancelled (paper Sec. 7.4).
CREATE TABLE recordings (
    id              INTEGER PRIMARY KEY AUTOINCREMENT,
    session_id      TEXT    NOT NULL,
    kind            TEXT    NOT NULL CHECK (kind IN ('key_points', 'orientation', 'portion')),
    points          TEXT    NOT NULL,
    s               TEXT    NOT NULL,
    started_at_s    REAL,
    finished_at_s   REAL,
    outcome         TEXT    NOT NULL CHECK (outcome IN ('finished', 'cancelled')),
    guide_id        INTEGER REFERENCES guides(id) ON DELETE SET NULL,
    guide_version   INTEGER,
    created_at      TEXT    NOT NULL
);
CREATE INDEX recordings_by_guide ON recordings(guide_id);
