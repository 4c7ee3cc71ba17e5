//! Ray casting of the synthetic scenes.

pub mod body;
pub mod primitives;
pub mod raycast;
pub mod room;
pub mod scene;
