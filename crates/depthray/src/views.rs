//! View presets (being written).
