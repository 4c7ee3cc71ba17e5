//! Data every stage reads without the renderer: the motion corpus ([`corpus`]), the datasets
//! researchers hold and the paper's protocols on them ([`benchmark`]), and atomic writes
//! ([`atomic`]).

pub mod atomic;
pub mod benchmark;
pub mod corpus;
