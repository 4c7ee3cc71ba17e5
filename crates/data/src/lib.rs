//! Data every stage reads without the renderer: the motion corpus ([`corpus`]), the datasets
//! researchers hold and the paper's protocols on them ([`benchmark`]), atomic writes
//! ([`atomic`]), and whether a JPEG or PNG frame is whole before it is decoded
//! ([`image_file`]).

pub mod atomic;
pub mod benchmark;
pub mod corpus;
pub mod image_file;
