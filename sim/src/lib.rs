//! # sim — kinematic simulation of a Stanford/JPL-like 3-finger hand
//!
//! Objects (cylinders, cubes, triangular prisms), a hand whose fingers T, 1, 2 reach bounded
//! workspaces, Brock-like tactile noise, the probing supervisor, the trial runner and the
//! recorder (DESIGN.md §5a, PAPER.md §5.1).
