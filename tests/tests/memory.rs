//! Memory: features and eval stream in chunks; their peak is checked against the documented bound.
