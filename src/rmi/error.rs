//! Errors of the RMI client: each says what it was waiting for and whether retrying can help.

use std::net::SocketAddr;

use super::framing::FramingError;

/// Why an RMI call failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RmiError {
    /// The controller did not accept the TCP connection. Fix: check the address, that the
    /// controller (or `geoloop serve`) runs and that no other client holds the session; retry.
    #[error("cannot connect to the RMI controller at {addr}: {message}")]
    Connect {
        /// The address tried.
        addr: SocketAddr,
        /// The operating system's message.
        message: String,
    },
    /// Sending failed: the connection is lost. Fix: connect again.
    #[error("socket error while {during}: {message}")]
    Io {
        /// What the client was doing.
        during: String,
        /// The operating system's message.
        message: String,
    },
    /// No reply in time. Retrying may help; a motion may still be running.
    #[error("no reply to {waiting_for} within {timeout_ms} ms")]
    Timeout {
        /// The reply awaited.
        waiting_for: String,
        /// The timeout.
        timeout_ms: u128,
    },
    /// The controller sent something that is not a line of RMI. Fix: check that the peer is an
    /// RMI controller.
    #[error("garbled reply from the controller: {0}")]
    Framing(FramingError),
    /// The controller closed the connection. Fix: connect again.
    #[error("the controller closed the connection while {during}")]
    Closed {
        /// What the client was doing.
        during: String,
    },
    /// A reply that is not an RMI packet, or not the one awaited.
    #[error("unexpected reply while waiting for {expected}: {got}")]
    Unexpected {
        /// The reply awaited.
        expected: String,
        /// The line received (first 200 characters).
        got: String,
    },
    /// The controller refused a command (non-zero ErrorID). Fix: see the text; FRC_Reset clears it.
    #[error("the controller refused {packet} with ErrorID {error_id}: {text}")]
    Refused {
        /// The packet refused.
        packet: String,
        /// Its ErrorID.
        error_id: u32,
        /// The controller's explanation.
        text: String,
    },
    /// An instruction was refused or failed. The stream is out of step: abort and initialize.
    #[error(
        "instruction {instruction} (SequenceID {sequence_id}) failed with ErrorID {error_id}: {text}"
    )]
    InstructionFailed {
        /// Its wire name.
        instruction: String,
        /// Its SequenceID.
        sequence_id: u32,
        /// Its ErrorID.
        error_id: u32,
        /// The controller's explanation.
        text: String,
    },
    /// The controller raised an alarm (a limit, an E-stop) while instruction `sequence_id` ran
    /// (its unsolicited FRC_SystemFault): the motion stopped, the instructions in flight were
    /// dropped, and RMI is held. Fix: clear the cause, then FRC_Reset and FRC_Initialize
    /// ([`crate::rmi::RmiClient::start`] does both).
    #[error(
        "the controller raised an alarm while instruction SequenceID {sequence_id} ran: {alarm}; RMI is held until FRC_Reset"
    )]
    SystemFault {
        /// The SequenceID the FRC_SystemFault named.
        sequence_id: u32,
        /// The alarm, as FRC_ReadError gives it ("MOTN-017 Limit error").
        alarm: String,
    },
    /// An argument the client will not send (non-finite joint, speed outside 0..100).
    #[error("bad argument: {what}")]
    BadArgument {
        /// What was wrong and what is accepted.
        what: String,
    },
}

impl RmiError {
    /// Whether a retry of the same call may succeed (timeouts, refused connections).
    pub fn retry_may_help(&self) -> bool {
        matches!(self, RmiError::Timeout { .. } | RmiError::Connect { .. })
    }
}
