//! Data every stage reads without the renderer: the motion corpus ([`corpus`]) and atomic
//! writes ([`atomic`]).

pub mod atomic;
pub mod benchmark;
pub mod corpus;
