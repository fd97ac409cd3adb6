-- sherd catalogue, schema version 5: profile drawings imported as finds, profile descriptors,
-- the lists of most similar finds, and the details of type assignments.

-- A profile drawing (SVG) imported as a find without a scan, e.g. a type's reference drawing
-- from a publication. The original is copied to drawings/<sha256>.svg and never modified; the
-- profile read from it (outer and inner wall, section, lip; in mm when mm_per_unit is known,
-- else in the drawing's units) is kept as JSON.
CREATE TABLE drawings (
    id               INTEGER PRIMARY KEY,
    find_id          INTEGER NOT NULL REFERENCES finds(id) ON DELETE CASCADE,
    file             TEXT NOT NULL,            -- relative to the archive folder
    original_name    TEXT NOT NULL,
    original_path    TEXT,
    sha256           TEXT NOT NULL CHECK (length(sha256) = 64),
    bytes            INTEGER NOT NULL,
    mm_per_unit      REAL,                     -- NULL: the drawing has no absolute scale
    axis             TEXT NOT NULL,            -- line, floor_cut, given, assumed
    side             TEXT NOT NULL CHECK (side IN ('left', 'right')),
    profile          TEXT NOT NULL CHECK (json_valid(profile)),
    parameters       TEXT NOT NULL DEFAULT '{}' CHECK (json_valid(parameters)),
    software_version TEXT NOT NULL,
    imported_at      TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%SZ', 'now')),
    UNIQUE (find_id, sha256)
);
CREATE INDEX drawings_find ON drawings(find_id);

-- One profile descriptor per find, made from its measurement ('measure': analyses.id) or its
-- drawing ('drawing': drawings.id); stale when that source or the parameters change.
CREATE TABLE descriptors (
    id               INTEGER PRIMARY KEY,
    find_id          INTEGER NOT NULL UNIQUE REFERENCES finds(id) ON DELETE CASCADE,
    source           TEXT NOT NULL CHECK (source IN ('measure', 'drawing')),
    source_id        INTEGER NOT NULL,
    method           TEXT NOT NULL,
    parameters       TEXT NOT NULL DEFAULT '{}' CHECK (json_valid(parameters)),
    data             BLOB NOT NULL,
    software_version TEXT NOT NULL,
    input_sha256     TEXT NOT NULL,
    created_at       TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%SZ', 'now'))
);

-- The most similar finds of a find by one distance method, nearest first.
CREATE TABLE similar_finds (
    id               INTEGER PRIMARY KEY,
    find_id          INTEGER NOT NULL REFERENCES finds(id) ON DELETE CASCADE,
    other_id         INTEGER NOT NULL REFERENCES finds(id) ON DELETE CASCADE,
    rank             INTEGER NOT NULL CHECK (rank >= 1),
    distance         REAL NOT NULL,
    space            TEXT NOT NULL,
    differs_at       TEXT CHECK (differs_at IS NULL OR json_valid(differs_at)),
    method           TEXT NOT NULL,
    parameters       TEXT NOT NULL DEFAULT '{}' CHECK (json_valid(parameters)),
    software_version TEXT NOT NULL,
    created_at       TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%SZ', 'now')),
    UNIQUE (find_id, method, rank)
);
CREATE INDEX similar_finds_other ON similar_finds(other_id);

-- Type assignments: the distance to the type's nearest reference, that reference, and the
-- next best types ([{"type": name, "distance": d}, ...]).
ALTER TABLE type_assignments ADD COLUMN distance REAL;
ALTER TABLE type_assignments ADD COLUMN reference_id INTEGER REFERENCES finds(id) ON DELETE SET NULL;
ALTER TABLE type_assignments ADD COLUMN candidates TEXT NOT NULL DEFAULT '[]' CHECK (json_valid(candidates));
