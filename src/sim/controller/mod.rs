//! The twin's Fanuc RMI controller: what a real R-30iB Plus with option R912 serves, so that the
//! client that drives the twin ([`crate::rmi::RmiClient`]) is the client that drives a real cell.
//!
//! | file | what |
//! |---|---|
//! | `drive.rs` | [`ArmDrive`] (the arm behind the controller: [`KinematicArm`], or the rapier `sim::arm::SimArm`) |
//! | `core.rs` | [`ControllerCore`]: packets in, replies out, the instruction queue, ticks |
//! | `server.rs` | [`RmiServer`]: startup and session ports on 127.0.0.1, the simulation thread |

mod core;
mod drive;
mod server;

pub use self::core::{
    AdmittedInstruction, ControllerConfig, ControllerCore, ControllerEvent, FINE_IN_POSITION_RAD,
    FaultAction, InjectedFault, OutputWrite, RefusalLog, ReplyObject,
};
pub use drive::{ArmDrive, KinematicArm, TICK_S};
pub use server::{DEFAULT_STARTUP_PORT, RmiServer, ServerConfig, ServerError};
