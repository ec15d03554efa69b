-- Libraries of guides (docs/blending.md "Libraries"): a named set of guides for one task.
-- guide_ids is a JSON array of guide ids in the order they joined; a guide deleted since is
-- left out when the library is read.
CREATE TABLE libraries (
    id                INTEGER PRIMARY KEY AUTOINCREMENT,
    name              TEXT    NOT NULL,
    guide_ids         TEXT    NOT NULL,
    merge_threshold_m REAL    NOT NULL CHECK (merge_threshold_m > 0),
    created_at        TEXT    NOT NULL,
    updated_at        TEXT    NOT NULL
);
