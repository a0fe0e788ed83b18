//! The arm: ArcMate 100iB / M-6iB kinematics (forward, inverse, Jacobian), joint limits,
//! nominal and true geometry, the tool and its markers.
