//! Scene files (TOML): schema, loading and validation, for the twin and the real cell.
