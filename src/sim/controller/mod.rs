//! The twin's Fanuc RMI controller: what a real R-30iB Plus with option R912 serves, so that the
//! client that drives the twin ([`crate::rmi::RmiClient`]) is the client that drives a real cell.
//!
//! | file | what |
//! |---|---|
//! | `drive.rs` | [`ArmDrive`] (the arm behind the controller: [`KinematicArm`], or the rapier `sim::arm::SimArm`) |
//! | `core.rs` | [`ControllerCore`]: packets in, replies out, the instruction queue, ticks |
//! | `lockstep.rs` | [`LockstepController`]: the core in lock-step with an in-process client (deterministic) |
//! | `server.rs` | [`RmiServer`]: startup and session ports on 127.0.0.1, the simulation thread |

mod core;
mod drive;
mod lockstep;
mod server;

pub use self::core::{
    AdmittedInstruction, ControllerBehaviour, ControllerConfig, ControllerCore, ControllerEvent,
    EMERGENCY_STOP_ALARM, FINE_IN_POSITION_RAD, FaultAction, GROUP_MAX, GroupFollower,
    InjectedFault, LIMIT_ALARM, NUMBER_UFRAME, NUMBER_UTOOL, OutputWrite, RefusalLog, ReplyObject,
    SecondConnect, UNREACHABLE_ALARM,
};
pub use drive::{ArmDrive, KinematicArm, TICK_S};
pub use lockstep::{LockstepController, LockstepError, LockstepTransport, SETTLE_LIMIT_S};
pub use server::{DEFAULT_STARTUP_PORT, RmiServer, ServerConfig, ServerError, startup_reply};
