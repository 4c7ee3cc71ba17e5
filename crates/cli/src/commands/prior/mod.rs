//! `egomocap train prior`, `egomocap refine` and `egomocap eval prior`: the motion prior's
//! training, the refinement of pose files, and the comparison of every refinement method.

mod eval;
mod refine;
mod train;

pub use eval::eval;
pub use refine::refine_file;
pub use train::train;
