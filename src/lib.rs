//! # geoloop
//!
//! Closed cut and weld outlines, defined as CAD paths, traced by an industrial robot onto
//! curved parts of unknown geometry, guided only by uncalibrated cameras and a 7x7 laser spot
//! grid: the camera-space manipulation method of the paper in `shared/paper/`, plus a
//! physics-simulated digital twin of the whole cell.
//!
//! Data flows through the modules in this order:
//!
//! | step | module |
//! |---|---|
//! | scene file (twin and real cell) | [`scene`] |
//! | the cell: images, joints, laser, motion | [`cell`] (the twin lives in [`sim`], the wire in [`rmi`]) |
//! | view parameters (eq 1, 2), spots, location (eq 3) | [`vision`] |
//! | surface model (eq 5, 6) | [`surface`] |
//! | geodesics (eq 4), shooting | [`geodesic`] |
//! | CAD path, reversal (eq 7) | [`cad`] |
//! | mapping strategies (eq 8, 9), tool poses | [`plan`] |
//! | arm kinematics | [`robot`] |
//! | the whole maneuver over a cell, steps and timings | [`maneuver`] |
//! | recordings | [`record`] |
//! | the operator's page in the browser | [`console`] |
//! | sweep results files, their summary and plots | [`sweep`], [`report`] |
//!
//! Units: millimetres and radians in code; frames are named in identifiers
//! (`spot_in_base`, `base_from_tcp`). The planning modules (`cad`, `vision`, `surface`,
//! `geodesic`, `plan`, `robot`) never import [`sim`]: the planner only gets what a real cell gives.

pub mod author;
pub mod cad;
pub mod cell;
pub mod cli;
pub mod console;
pub mod files;
pub mod geodesic;
pub mod maneuver;
pub mod optics;
pub mod plan;
pub mod record;
pub mod report;
pub mod rmi;
pub mod robot;
pub mod scene;
pub mod sim;
pub mod surface;
pub mod sweep;
pub mod vision;
