//! Scene generators shared by tests, examples and benchmarks (being written).
