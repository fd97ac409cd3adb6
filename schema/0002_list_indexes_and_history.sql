-- sherd catalogue, schema version 2: natural order of inventory numbers, indexes for the
-- sorted and filtered finds list, and a history of metadata edits (old and new values), so an
-- edit can be undone and audited.

-- Inventory numbers sort naturally (KBS-G3-1 before KBS-G12-1): the key is computed by sherd
-- (`sherd_natural_key`, registered on every connection sherd opens) when a find is written.
ALTER TABLE finds ADD COLUMN inventory_sort TEXT NOT NULL DEFAULT '';
UPDATE finds SET inventory_sort = sherd_natural_key(inventory_no);
CREATE INDEX finds_inventory_sort ON finds(inventory_sort, inventory_no);

-- the list sorts by a column with ties broken by inventory number
CREATE INDEX finds_site ON finds(site COLLATE NOCASE, inventory_sort, inventory_no);
CREATE INDEX finds_period ON finds(period COLLATE NOCASE, inventory_sort, inventory_no);
CREATE INDEX finds_object_type ON finds(object_type COLLATE NOCASE, inventory_sort, inventory_no);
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
