//! A correction of the nominal kinematics' millimetre: the strain that the arm's link errors
//! put between where the nominal forward kinematics says the faceplate is and where it is.
//!
//! Over a region of a few hundred millimetres the difference between the true and the nominal
//! faceplate positions is, to first order, an affine map: a rigid motion (harmless: the views
//! absorb it) and a strain of a few tenths of a per mille (which camera-space manipulation
//! cannot see: the spots, the path and the tool are all measured in the nominal frame, and a
//! length laid out there comes out on the part stretched by the strain). A
//! [`FlangeCorrection`] carries the nominal faceplate positions into a frame of true
//! millimetres, `x0 + S (x - x0)` with `S` symmetric near the identity, and back; the
//! faceplate's rotation is left as the nominal kinematics give it. The maneuver estimates it
//! from the tool's markers at the calibration poses (`maneuver::calibrate::strain`).

use nalgebra::{Isometry3, Matrix3, Point3, Translation3};
use serde::{Deserialize, Serialize};

/// The faceplate's position carried from the nominal frame into true millimetres about
/// `centre_in_base`: `centre + strain (x - centre)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FlangeCorrection {
    /// The point the strain is taken about, base frame, mm (it stays where it is).
    pub centre_in_base: Point3<f64>,
    /// Symmetric, near the identity: true millimetres per nominal millimetre.
    pub strain: Matrix3<f64>,
}

impl FlangeCorrection {
    /// The correction by `strain` about `centre_in_base`; `None` when `strain` is not
    /// invertible or not finite.
    pub fn new(centre_in_base: Point3<f64>, strain: Matrix3<f64>) -> Option<Self> {
        if !strain.iter().all(|v| v.is_finite()) || !centre_in_base.iter().all(|v| v.is_finite()) {
            return None;
        }
        strain.try_inverse()?;
        Some(Self {
            centre_in_base,
            strain,
        })
    }

    /// The largest stretch of the strain, parts per million (its eigenvalues' largest distance
    /// from 1).
    pub fn largest_strain_ppm(&self) -> f64 {
        let symmetric = (self.strain + self.strain.transpose()) / 2.0;
        symmetric
            .symmetric_eigenvalues()
            .iter()
            .map(|e| (e - 1.0).abs() * 1e6)
            .fold(0.0, f64::max)
    }

    /// A nominal faceplate pose in true millimetres.
    pub fn corrected(&self, nominal: &Isometry3<f64>) -> Isometry3<f64> {
        let x = Point3::from(nominal.translation.vector);
        let moved = self.centre_in_base + self.strain * (x - self.centre_in_base);
        Isometry3::from_parts(Translation3::from(moved.coords), nominal.rotation)
    }

    /// The nominal faceplate pose of a pose in true millimetres ([`Self::corrected`] undone;
    /// a singular strain, which [`Self::new`] refuses, leaves the pose as it is).
    pub fn nominal(&self, corrected: &Isometry3<f64>) -> Isometry3<f64> {
        let x = Point3::from(corrected.translation.vector);
        let offset = x - self.centre_in_base;
        let back = self.centre_in_base + self.strain.lu().solve(&offset).unwrap_or(offset);
        Isometry3::from_parts(Translation3::from(back.coords), corrected.rotation)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector3};

    #[test]
    fn a_corrected_pose_goes_back_to_the_nominal_one_and_the_centre_stays() {
        let strain = Matrix3::new(1.001, 2e-4, 0.0, 2e-4, 0.9995, -1e-4, 0.0, -1e-4, 1.0003);
        let centre = Point3::new(850.0, 0.0, 40.0);
        let c = FlangeCorrection::new(centre, strain).unwrap();
        let pose = Isometry3::from_parts(
            Translation3::new(1000.0, -120.0, 300.0),
            UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1),
        );
        let there = c.corrected(&pose);
        assert!((c.nominal(&there).translation.vector - pose.translation.vector).norm() < 1e-9);
        assert_eq!(there.rotation, pose.rotation);
        // 150 mm along x from the centre, stretched by 1000 ppm: 0.15 mm farther.
        let along = Isometry3::translation(1000.0, 0.0, 40.0);
        let moved = c.corrected(&along).translation.vector - Vector3::new(850.0, 0.0, 40.0);
        assert!((moved.x - 150.15).abs() < 1e-9, "{moved}");
        let at_centre = Isometry3::translation(centre.x, centre.y, centre.z);
        assert!((c.corrected(&at_centre).translation.vector - centre.coords).norm() < 1e-12);
        assert!((c.largest_strain_ppm() - 1000.0).abs() < 100.0);
        assert!(FlangeCorrection::new(centre, Matrix3::zeros()).is_none());
    }
}
