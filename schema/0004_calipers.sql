-- Wall-thickness readings taken with calipers by the archivist, per find: the thickness of
-- the wall (mm) at a height above the base plane (mm). They drive the completion of the inner
-- wall where it could not be scanned; editing them replaces the find's set.
CREATE TABLE caliper_readings (
    id           INTEGER PRIMARY KEY,
    find_id      INTEGER NOT NULL REFERENCES finds(id) ON DELETE CASCADE,
    z_mm         REAL NOT NULL CHECK (z_mm >= 0),
    thickness_mm REAL NOT NULL CHECK (thickness_mm > 0),
    created_at   TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%SZ', 'now')),
    UNIQUE (find_id, z_mm)
);
CREATE INDEX caliper_readings_find ON caliper_readings(find_id);
