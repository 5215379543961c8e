//! # schemas — the messages graspbag records and reads
//!
//! The `graspbag_msgs` ROS 2 message definitions (the `.msg` files in `schemas/msg/`), their Rust
//! types, the CDR codec, a decoder driven by any `ros2msg` schema text, and rosbag2-compatible
//! MCAP reading and writing (DESIGN.md §2).
#![deny(missing_docs)]

pub mod arrow;
pub mod bag;
pub mod cdr;
pub mod dynamic;
pub mod error;
pub mod inspect;
pub mod interop;
pub mod msgs;
pub mod rihs01;
pub mod ros2msg;
pub mod tables;
pub mod topics;

#[cfg(test)]
mod test_support;
