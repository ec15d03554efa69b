-- A session's guide set (docs/blending.md): members {id, version, follow}, the blend
-- parameters and the library it came from, JSON (storage::StoredGuideSet); NULL: one guide
-- or none.
ALTER TABLE sessions ADD COLUMN guide_set TEXT;
