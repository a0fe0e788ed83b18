//! The digital twin: world meshes, laser raycasts, the offscreen renderer, arm dynamics, the
//! RMI controller server, the whole twin cell served over RMI and HTTP (`cell_server`, for
//! `geoloop serve`) and ground truth. Only tests, the evaluator and recordings read it.

pub mod arm;
pub mod cell;
pub mod cell_server;
pub mod controller;
pub mod render;
pub mod truth;
pub mod world;

pub use cell::{FrameInputs, SimCell, SimCellConfig, SimCellError, SimTruth, TrueToolSample};
