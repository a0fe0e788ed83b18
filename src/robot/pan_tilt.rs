//! A pan-tilt laser head: a head that stands in the cell on two axes, driven by the robot
//! controller's group outputs and read back on its group inputs.
//!
//! The head's frame (+z the central beam) at pan = tilt = 0 looks straight down, its +x along
//! the frame's +x. Tilt turns it about its +x axis, pan about the vertical through the pivot:
//! `frame_from_head = T(pivot) * B * Rz(pan) * Rx(tilt) * Rx(180 deg)`, so the beam runs along
//! `B * (-sin(tilt) sin(pan), sin(tilt) cos(pan), -cos(tilt))`, where `B` is how the unit's
//! base stands (level: the identity).
//!
//! Each axis's set-point is one group output (GO, 16 signals: 0..=65535), `zero_count +
//! angle_deg * counts_per_deg` rounded; its position comes back on the group input of the same
//! number (GI), as a pan-tilt unit's drive reports it. Why group I/O: RMI's motion instructions
//! drive motion group 1 only (a second group's axes would need a TP program of their own), and
//! an analog output's set-point drifts with the amplifier; a group output is an exact integer,
//! written with one FRC_WriteGOUT, and the head's drive (a PLC or a stepper controller) reads it
//! directly.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

/// The largest value a group output takes: 16 signals.
pub const GROUP_COUNTS: u32 = u16::MAX as u32;

/// Default counts per degree of a pan-tilt axis (0.01 degree resolution).
pub const DEFAULT_COUNTS_PER_DEG: f64 = 100.0;

/// Default count at an axis's zero (the middle of 16 bits: +-327 degrees at 100 per degree).
pub const DEFAULT_ZERO_COUNT: u32 = 32768;

/// Default pan and tilt ranges, degrees.
pub const DEFAULT_PAN_LIMITS_DEG: [f64; 2] = [-170.0, 170.0];
pub const DEFAULT_TILT_LIMITS_DEG: [f64; 2] = [-60.0, 60.0];

/// A pan-tilt head's geometry and its drive's encoding.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PanTiltHead {
    /// Where both axes meet (the beams start there), mm, in the frame the head is given in (the
    /// world for the twin's truth, the robot's base frame for the job).
    pub pivot_mm: Point3<f64>,
    /// The unit's base as it stands, turned from level (identity: the pan axis vertical, zero
    /// pan and tilt looking straight down with the head's +x along the frame's +x).
    pub base_rotation: UnitQuaternion<f64>,
    /// The group output that sets the pan axis, and the group input that reports it.
    pub pan_port: u32,
    /// The group output that sets the tilt axis, and the group input that reports it.
    pub tilt_port: u32,
    /// Counts per degree on both axes.
    pub counts_per_deg: f64,
    /// The count at an axis's zero.
    pub zero_count: u32,
    /// The pan axis's range, degrees (lowest, highest).
    pub pan_limits_deg: [f64; 2],
    /// The tilt axis's range, degrees (lowest, highest).
    pub tilt_limits_deg: [f64; 2],
}

/// Why a pan-tilt head cannot take an aim.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PanTiltError {
    /// The target lies at the pivot, or above the head's horizon.
    #[error(
        "the pan-tilt head at {pivot_mm:?} mm cannot aim at {target_mm:?} mm: {why}; accepted: a point below the pivot, within the tilt range {tilt_limits_deg:?} deg of straight down"
    )]
    Unreachable {
        pivot_mm: [f64; 3],
        target_mm: [f64; 3],
        tilt_limits_deg: [f64; 2],
        why: String,
    },
    /// An angle the axis's group output cannot carry.
    #[error(
        "the pan-tilt head's {axis} angle {angle_deg:.2} deg is count {count:.0}, outside the group output's 0..{max}"
    )]
    Count {
        axis: &'static str,
        angle_deg: f64,
        count: f64,
        max: u32,
    },
}

/// Pan and tilt of one aim, degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PanTiltDeg {
    pub pan_deg: f64,
    pub tilt_deg: f64,
}

impl PanTiltHead {
    /// A head at `pivot_mm` on ports 1 (pan) and 2 (tilt), default encoding and ranges.
    pub fn at(pivot_mm: Point3<f64>) -> Self {
        PanTiltHead {
            pivot_mm,
            base_rotation: UnitQuaternion::identity(),
            pan_port: 1,
            tilt_port: 2,
            counts_per_deg: DEFAULT_COUNTS_PER_DEG,
            zero_count: DEFAULT_ZERO_COUNT,
            pan_limits_deg: DEFAULT_PAN_LIMITS_DEG,
            tilt_limits_deg: DEFAULT_TILT_LIMITS_DEG,
        }
    }

    /// The head's frame (+z the central beam) at `aim`, in the frame the pivot is given in.
    pub fn frame_from_head(&self, aim: PanTiltDeg) -> Isometry3<f64> {
        let rotation = self.base_rotation
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), aim.pan_deg.to_radians())
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), aim.tilt_deg.to_radians())
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        Isometry3::from_parts(Translation3::from(self.pivot_mm.coords), rotation)
    }

    /// The pan and tilt that put the central beam through `target` (same frame as the pivot):
    /// pan within +-90 degrees (tilt signed), then the ranges checked.
    pub fn aim_at(&self, target: &Point3<f64>) -> Result<PanTiltDeg, PanTiltError> {
        let unreachable = |why: String| PanTiltError::Unreachable {
            pivot_mm: self.pivot_mm.coords.into(),
            target_mm: target.coords.into(),
            tilt_limits_deg: self.tilt_limits_deg,
            why,
        };
        let to_target = self.base_rotation.inverse() * (target - self.pivot_mm);
        let Some(beam) = to_target.try_normalize(1e-9) else {
            return Err(unreachable("the target is the pivot".into()));
        };
        if beam.z >= 0.0 {
            return Err(unreachable("the target is not below the pivot".into()));
        }
        let sideways = beam.x.hypot(beam.y);
        let mut tilt = sideways.atan2(-beam.z);
        let mut pan = if sideways < 1e-12 {
            0.0
        } else {
            (-beam.x).atan2(beam.y)
        };
        let quarter = std::f64::consts::FRAC_PI_2;
        if pan > quarter {
            pan -= std::f64::consts::PI;
            tilt = -tilt;
        } else if pan < -quarter {
            pan += std::f64::consts::PI;
            tilt = -tilt;
        }
        let aim = PanTiltDeg {
            pan_deg: pan.to_degrees(),
            tilt_deg: tilt.to_degrees(),
        };
        let within = |v: f64, [lo, hi]: [f64; 2]| (lo..=hi).contains(&v);
        if !within(aim.tilt_deg, self.tilt_limits_deg) {
            return Err(unreachable(format!(
                "it needs a tilt of {:.1} deg",
                aim.tilt_deg
            )));
        }
        if !within(aim.pan_deg, self.pan_limits_deg) {
            return Err(unreachable(format!(
                "it needs a pan of {:.1} deg, outside the pan range {:?} deg",
                aim.pan_deg, self.pan_limits_deg
            )));
        }
        Ok(aim)
    }

    /// The group outputs' counts of `aim`: (pan, tilt).
    pub fn counts(&self, aim: PanTiltDeg) -> Result<(u32, u32), PanTiltError> {
        let count = |axis: &'static str, angle_deg: f64| {
            let count = (self.zero_count as f64 + angle_deg * self.counts_per_deg).round();
            if (0.0..=GROUP_COUNTS as f64).contains(&count) {
                Ok(count as u32)
            } else {
                Err(PanTiltError::Count {
                    axis,
                    angle_deg,
                    count,
                    max: GROUP_COUNTS,
                })
            }
        };
        Ok((count("pan", aim.pan_deg)?, count("tilt", aim.tilt_deg)?))
    }

    /// The aim the group inputs' counts `(pan, tilt)` report.
    pub fn aim_of_counts(&self, (pan, tilt): (u32, u32)) -> PanTiltDeg {
        let angle = |count: u32| (count as f64 - self.zero_count as f64) / self.counts_per_deg;
        PanTiltDeg {
            pan_deg: angle(pan),
            tilt_deg: angle(tilt),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn head() -> PanTiltHead {
        PanTiltHead::at(Point3::new(100.0, -50.0, 800.0))
    }

    #[test]
    fn the_beam_runs_through_the_aimed_point_and_zero_looks_straight_down() {
        let h = head();
        let zero = h.frame_from_head(PanTiltDeg {
            pan_deg: 0.0,
            tilt_deg: 0.0,
        });
        let beam = zero.rotation * Vector3::z();
        assert!((beam - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
        for target in [
            Point3::new(300.0, 100.0, 0.0),
            Point3::new(-200.0, -400.0, 50.0),
            Point3::new(100.0, -50.0, 10.0),
            Point3::new(150.0, -500.0, 200.0),
        ] {
            check_aim(&h, &target);
        }
        // A unit standing turned by 3 degrees still puts its beam through the target.
        let mut turned = h;
        turned.base_rotation = UnitQuaternion::from_euler_angles(0.03, -0.05, 0.4);
        for target in [
            Point3::new(300.0, 100.0, 0.0),
            Point3::new(-20.0, 40.0, 90.0),
        ] {
            check_aim(&turned, &target);
        }
    }

    fn check_aim(h: &PanTiltHead, target: &Point3<f64>) {
        let aim = h.aim_at(target).unwrap();
        assert!(aim.pan_deg.abs() <= 90.0);
        let frame = h.frame_from_head(aim);
        let beam = frame.rotation * Vector3::z();
        let to = (target - h.pivot_mm).normalize();
        assert!((beam - to).norm() < 1e-12, "{aim:?}: {beam} vs {to}");
    }

    #[test]
    fn the_tilt_is_the_angle_from_straight_down() {
        // Analytic: a target 600 below and 600 sideways is 45 degrees off the vertical.
        let h = head();
        let aim = h
            .aim_at(&(h.pivot_mm + Vector3::new(600.0, 0.0, -600.0)))
            .unwrap();
        assert!((aim.tilt_deg.abs() - 45.0).abs() < 1e-9);
        assert!((aim.pan_deg.abs() - 90.0).abs() < 1e-9);
    }

    #[test]
    fn aims_beyond_the_ranges_or_above_the_head_are_refused_by_name() {
        let h = head();
        let high = h.aim_at(&Point3::new(0.0, 0.0, 900.0)).unwrap_err();
        assert!(high.to_string().contains("not below the pivot"), "{high}");
        let wide = h
            .aim_at(&(h.pivot_mm + Vector3::new(0.0, 1000.0, -100.0)))
            .unwrap_err();
        assert!(wide.to_string().contains("tilt of"), "{wide}");
    }

    #[test]
    fn counts_round_trip_to_a_hundredth_of_a_degree_and_out_of_range_is_refused() {
        let h = head();
        let aim = PanTiltDeg {
            pan_deg: 12.345,
            tilt_deg: -33.333,
        };
        let counts = h.counts(aim).unwrap();
        assert_eq!(counts, (32768 + 1235, 32768 - 3333));
        let back = h.aim_of_counts(counts);
        assert!((back.pan_deg - aim.pan_deg).abs() <= 0.005);
        assert!((back.tilt_deg - aim.tilt_deg).abs() <= 0.005);
        let too_far = h.counts(PanTiltDeg {
            pan_deg: 400.0,
            tilt_deg: 0.0,
        });
        assert!(matches!(
            too_far,
            Err(PanTiltError::Count { axis: "pan", .. })
        ));
    }
}
