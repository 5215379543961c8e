//! # ingest — recordings to Parquet observation tables
//!
//! Turns rosbag2/MCAP grasp recordings into the probes, segments and trials tables of DESIGN.md §4.
//! Not built yet: `graspbag ingest` says so and exits 2.
