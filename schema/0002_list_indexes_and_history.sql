-- sherd catalogue, schema version 2: indexes for the sorted and filtered finds list, and a
-- history of metadata edits (old and new values), so an edit can be undone and audited.

-- the list sorts by a column with ties broken by inventory number
CREATE INDEX finds_site ON finds(site COLLATE NOCASE, inventory_no);
CREATE INDEX finds_period ON finds(period COLLATE NOCASE, inventory_no);
CREATE INDEX finds_object_type ON finds(object_type COLLATE NOCASE, inventory_no);
CREATE INDEX jobs_find ON jobs(find_id, id);

CREATE TABLE find_history (
    id         INTEGER PRIMARY KEY,
    find_id    INTEGER NOT NULL REFERENCES finds(id) ON DELETE CASCADE,
    action     TEXT NOT NULL CHECK (action IN ('create', 'update', 'import')),
    old_values TEXT CHECK (old_values IS NULL OR json_valid(old_values)),
    new_values TEXT NOT NULL CHECK (json_valid(new_values)),
    source     TEXT,                              -- manifest path and line, or 'tui', 'cli'
    changed_at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%SZ', 'now'))
);
CREATE INDEX find_history_find ON find_history(find_id);
