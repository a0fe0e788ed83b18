//! tmp
pub mod camera_model;
pub mod location;
pub mod matching;
pub mod view_estimation;
