//! # learn — models of control dynamics, membership state and Q-learning
//!
//! Fits the generative models of each controller's (ε, ε̇) dynamics, estimates the membership
//! pattern q, learns controller switching with Q-learning (reward 1 − μ0), and runs the paper's
//! study (DESIGN.md §5). Not built yet: `fit`, `learn` and `experiment` say so and exit 2.
