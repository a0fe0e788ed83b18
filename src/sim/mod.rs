//! The digital twin: world meshes, laser raycasts, the offscreen renderer, arm dynamics, the
//! RMI controller server and ground truth. Only tests, the evaluator and recordings read it.

pub mod arm;
pub mod controller;
pub mod render;
pub mod truth;
pub mod world;
