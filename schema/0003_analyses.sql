-- One row per find and kind of analysis ('measure': orientation, profile and measurements):
-- the whole result as JSON (orientation, flags with the reasons for missing values) with its
-- provenance. The measurements and profiles it produced point to it and go with it when it is
-- replaced.
CREATE TABLE analyses (
    id               INTEGER PRIMARY KEY,
    find_id          INTEGER NOT NULL REFERENCES finds(id) ON DELETE CASCADE,
    scan_id          INTEGER REFERENCES scans(id) ON DELETE CASCADE,
    kind             TEXT NOT NULL,
    method           TEXT NOT NULL,
    parameters       TEXT NOT NULL DEFAULT '{}' CHECK (json_valid(parameters)),
    result           TEXT NOT NULL CHECK (json_valid(result)),
    software_version TEXT NOT NULL,
    input_sha256     TEXT NOT NULL,
    seconds          REAL,
    created_at       TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%SZ', 'now')),
    UNIQUE (find_id, kind)
);

ALTER TABLE measurements ADD COLUMN analysis_id INTEGER REFERENCES analyses(id) ON DELETE CASCADE;
ALTER TABLE profiles ADD COLUMN analysis_id INTEGER REFERENCES analyses(id) ON DELETE CASCADE;
CREATE INDEX measurements_analysis ON measurements(analysis_id);
CREATE INDEX profiles_analysis ON profiles(analysis_id);
