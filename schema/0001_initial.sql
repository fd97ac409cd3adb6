-- sherd catalogue, schema version 1: finds, scans, derived results, types, jobs.
-- Every derived row records its method, parameters (JSON), software version and the sha256
-- of its input, so it can be regenerated and checked for staleness.

CREATE TABLE finds (
    id           INTEGER PRIMARY KEY,
    inventory_no TEXT NOT NULL UNIQUE CHECK (length(trim(inventory_no)) > 0),
    site         TEXT,
    context      TEXT,
    period       TEXT,
    material     TEXT,
    object_type  TEXT,
    description  TEXT,
    -- free attributes: a JSON array of [name, value] pairs, in manifest column order
    attributes   TEXT NOT NULL DEFAULT '[]' CHECK (json_valid(attributes)),
    created_at   TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%SZ', 'now')),
    updated_at   TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%SZ', 'now'))
);

CREATE TABLE scans (
    id                 INTEGER PRIMARY KEY,
    find_id            INTEGER NOT NULL REFERENCES finds(id) ON DELETE CASCADE,
    file               TEXT NOT NULL,            -- relative to the archive folder
    original_name      TEXT NOT NULL,
    original_path      TEXT,                     -- where it was imported from
    format             TEXT NOT NULL,
    sha256             TEXT NOT NULL CHECK (length(sha256) = 64),
    bytes              INTEGER NOT NULL,
    units              TEXT NOT NULL CHECK (units IN ('mm', 'cm', 'm')),
    units_guessed      INTEGER NOT NULL CHECK (units_guessed IN (0, 1)),
    vertices           INTEGER NOT NULL,
    faces              INTEGER NOT NULL,
    point_cloud        INTEGER NOT NULL CHECK (point_cloud IN (0, 1)),
    bbox_min_x_mm      REAL NOT NULL,
    bbox_min_y_mm      REAL NOT NULL,
    bbox_min_z_mm      REAL NOT NULL,
    bbox_max_x_mm      REAL NOT NULL,
    bbox_max_y_mm      REAL NOT NULL,
    bbox_max_z_mm      REAL NOT NULL,
    surface_area_mm2   REAL,
    volume_mm3         REAL,
    watertight         INTEGER NOT NULL CHECK (watertight IN (0, 1)),
    boundary_loops     INTEGER NOT NULL,
    components         INTEGER NOT NULL,
    non_manifold_edges INTEGER NOT NULL,
    degenerate_faces   INTEGER NOT NULL,
    mean_edge_mm       REAL,
    warnings           TEXT NOT NULL DEFAULT '[]' CHECK (json_valid(warnings)),
    software_version   TEXT NOT NULL,
    imported_at        TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%SZ', 'now')),
    UNIQUE (find_id, sha256)
);
CREATE INDEX scans_find ON scans(find_id);
CREATE INDEX scans_sha ON scans(sha256);

CREATE TABLE measurements (
    id               INTEGER PRIMARY KEY,
    find_id          INTEGER NOT NULL REFERENCES finds(id) ON DELETE CASCADE,
    scan_id          INTEGER REFERENCES scans(id) ON DELETE CASCADE,
    quantity         TEXT NOT NULL,
    value            REAL NOT NULL,
    unit             TEXT NOT NULL,
    uncertainty      REAL,
    method           TEXT NOT NULL,
    parameters       TEXT NOT NULL DEFAULT '{}' CHECK (json_valid(parameters)),
    software_version TEXT NOT NULL,
    input_sha256     TEXT NOT NULL,
    created_at       TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%SZ', 'now'))
);
CREATE INDEX measurements_find ON measurements(find_id, quantity);

CREATE TABLE profiles (
    id               INTEGER PRIMARY KEY,
    find_id          INTEGER NOT NULL REFERENCES finds(id) ON DELETE CASCADE,
    scan_id          INTEGER REFERENCES scans(id) ON DELETE CASCADE,
    kind             TEXT NOT NULL,              -- outer, inner, section, drawn, completed
    frame            TEXT NOT NULL DEFAULT '{}' CHECK (json_valid(frame)),
    -- JSON array of [r_mm, z_mm] points, and a parallel array of flags: 1 = reconstructed
    points           TEXT NOT NULL CHECK (json_valid(points)),
    reconstructed    TEXT NOT NULL DEFAULT '[]' CHECK (json_valid(reconstructed)),
    method           TEXT NOT NULL,
    parameters       TEXT NOT NULL DEFAULT '{}' CHECK (json_valid(parameters)),
    software_version TEXT NOT NULL,
    input_sha256     TEXT NOT NULL,
    created_at       TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%SZ', 'now'))
);
CREATE INDEX profiles_find ON profiles(find_id);

CREATE TABLE figures (
    id               INTEGER PRIMARY KEY,
    find_id          INTEGER REFERENCES finds(id) ON DELETE CASCADE,
    kind             TEXT NOT NULL,              -- render, plate, section, unrolling, ...
    style            TEXT,
    parameters       TEXT NOT NULL DEFAULT '{}' CHECK (json_valid(parameters)),
    file             TEXT NOT NULL,              -- relative to the archive folder
    sha256           TEXT NOT NULL,
    bytes            INTEGER NOT NULL,
    px_per_mm        REAL,
    software_version TEXT NOT NULL,
    input_sha256     TEXT NOT NULL,
    created_at       TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%SZ', 'now'))
);
CREATE INDEX figures_find ON figures(find_id);

CREATE TABLE types (
    id          INTEGER PRIMARY KEY,
    name        TEXT NOT NULL UNIQUE,
    description TEXT,
    origin      TEXT NOT NULL DEFAULT 'user',    -- user, cluster
    method      TEXT,
    parameters  TEXT NOT NULL DEFAULT '{}' CHECK (json_valid(parameters)),
    created_at  TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%SZ', 'now'))
);

CREATE TABLE type_assignments (
    id               INTEGER PRIMARY KEY,
    find_id          INTEGER NOT NULL REFERENCES finds(id) ON DELETE CASCADE,
    type_id          INTEGER NOT NULL REFERENCES types(id) ON DELETE CASCADE,
    confidence       REAL,
    is_reference     INTEGER NOT NULL DEFAULT 0 CHECK (is_reference IN (0, 1)),
    method           TEXT NOT NULL,
    parameters       TEXT NOT NULL DEFAULT '{}' CHECK (json_valid(parameters)),
    software_version TEXT NOT NULL,
    created_at       TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%SZ', 'now')),
    UNIQUE (find_id)
);
CREATE INDEX type_assignments_type ON type_assignments(type_id);

CREATE TABLE jobs (
    id          INTEGER PRIMARY KEY,
    kind        TEXT NOT NULL,
    find_id     INTEGER REFERENCES finds(id) ON DELETE SET NULL,
    state       TEXT NOT NULL DEFAULT 'queued'
                CHECK (state IN ('queued', 'running', 'done', 'failed', 'cancelled')),
    progress    REAL NOT NULL DEFAULT 0 CHECK (progress >= 0 AND progress <= 1),
    message     TEXT,
    error       TEXT,
    parameters  TEXT NOT NULL DEFAULT '{}' CHECK (json_valid(parameters)),
    created_at  TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%SZ', 'now')),
    started_at  TEXT,
    finished_at TEXT
);
CREATE INDEX jobs_state ON jobs(state);
