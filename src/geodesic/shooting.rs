//! Shooting: the geodesic from a start point to a target point of the surface as a boundary
//! value problem (the paper's "shooting method", ref. [11]).
//!
//! Unknowns: the initial direction angle phi in the tangent plane (about the guess direction)
//! and the length L. Residual: the local (x, y) of the end minus the target's. The Jacobian's
//! L column is the end direction (x', y') exactly; its phi column is a forward difference.
//! Damped Newton steps (halved until the miss shrinks, also when a trial leaves the model's
//! support) converge to the tolerance, measured as the 3D distance from the target.
//!
//! Written once over [`SurfaceWalker`] ([`shoot_between`]): on a surface model the residual is
//! the local (x, y) of the end minus the target's ([`shoot`]); on another walker it is the
//! walker's own two coordinates about the target.
//!
//! [`shoot_curve_between`] shoots a curve of constant geodesic curvature (a CAD arc) the same
//! way, with the direction and one more unknown ([`Freedom`]): the length, the curvature
//! fixed (the end moves along its own tangent as the length grows); or the curvature, the
//! length fixed (that column by a forward difference too). An arc's sides are shot the second
//! way: with the curvature fixed the end's distance from the start is stationary in the length
//! at a half circle (a slot's ends), and a target a little beyond the surface's half circle is
//! out of reach; with the length fixed the curvature moves the end well at every sweep. A
//! curve that closes on its start (a circle) needs a guess.

use nalgebra::{Matrix2, Point2, Point3, Vector2, Vector3};

use super::{ChartWalker, GeodesicError, GeodesicState, Integrator, SurfaceWalker};
use crate::surface::SurfaceModel;

/// Settings of the shooting iterations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShootingSettings {
    /// Largest accepted 3D distance between the end and the target, mm.
    pub tolerance_mm: f64,
    /// Newton iterations before giving up.
    pub max_iterations: usize,
}

impl Default for ShootingSettings {
    /// Tolerance 1e-7 mm (ten times tighter than the 1e-6 mm the planner promises), 40 iterations.
    fn default() -> Self {
        ShootingSettings {
            tolerance_mm: 1e-7,
            max_iterations: 40,
        }
    }
}

/// A first guess for the shot: initial direction (local frame, projected onto the tangent
/// plane) and length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShotGuess {
    pub direction_in_local: Vector3<f64>,
    pub length_mm: f64,
}

/// What a curved shot solves for beside the direction (module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Freedom {
    /// The length, at this fixed geodesic curvature (0: a geodesic), 1/mm.
    Length { curvature_per_mm: f64 },
    /// The geodesic curvature, at this fixed length, mm, from a first guess, 1/mm.
    Curvature {
        length_mm: f64,
        curvature_guess_per_mm: f64,
    },
}

/// A solved shot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shot<S = GeodesicState> {
    /// The start with the solved unit direction.
    pub start: S,
    /// The solved geodesic length, mm.
    pub length_mm: f64,
    /// The curve's geodesic curvature (0 for a geodesic), 1/mm.
    pub curvature_per_mm: f64,
    /// The state where the geodesic ends (on the target).
    pub end: S,
    /// 3D distance between the end and the target, mm.
    pub miss_mm: f64,
    pub iterations: usize,
}

struct Problem<'a, W: SurfaceWalker + ?Sized> {
    walker: &'a W,
    freedom: Freedom,
    /// The start state heading along the guess (phi = 0).
    first: W::State,
    target: W::Point,
    target_in_local: Point3<f64>,
}

struct Evaluation<S> {
    start: S,
    end: S,
    residual: Vector2<f64>,
    /// d residual / d length: the end direction in the residual's coordinates.
    rate: Vector2<f64>,
    miss_mm: f64,
}

/// The unknowns after one damped Newton step and what they give, if the miss shrank.
type Step<S> = Option<(f64, f64, Evaluation<S>)>;

impl<W: SurfaceWalker + ?Sized> Problem<'_, W> {
    /// One damped Newton step from (phi, second), halved until the miss shrinks (module doc);
    /// `None` where no step does.
    fn newton_step(
        &self,
        phi: f64,
        second: f64,
        current: &Evaluation<W::State>,
    ) -> Result<Step<W::State>, GeodesicError> {
        let d_phi = 1e-6;
        let nudged = self.evaluate(phi + d_phi, second)?;
        let second_column = match self.freedom {
            Freedom::Length { .. } => current.rate,
            Freedom::Curvature { length_mm, .. } => {
                let d_curvature = 1e-6 / length_mm;
                let bent = self.evaluate(phi, second + d_curvature)?;
                (bent.residual - current.residual) / d_curvature
            }
        };
        let jacobian =
            Matrix2::from_columns(&[(nudged.residual - current.residual) / d_phi, second_column]);
        let Some(step) = jacobian.lu().solve(&(-current.residual)) else {
            return Ok(None);
        };
        // Keep phi steps below 0.5 rad, and the length above half its value (or the sweep's
        // change below 0.5 rad).
        let second_limit = match self.freedom {
            Freedom::Length { .. } => 0.5 * second / (-step.y).max(1e-300),
            Freedom::Curvature { length_mm, .. } => 0.5 / (length_mm * step.y.abs()).max(1e-300),
        };
        let mut scale = 1.0_f64
            .min(0.5 / step.x.abs().max(1e-300))
            .min(second_limit);
        let mut improved = None;
        for _ in 0..30 {
            let trial_phi = phi + scale * step.x;
            let trial_second = second + scale * step.y;
            if let Ok(trial) = self.evaluate(trial_phi, trial_second)
                && trial.miss_mm < current.miss_mm
            {
                improved = Some((trial_phi, trial_second, trial));
                break;
            }
            scale *= 0.5;
        }
        Ok(improved)
    }

    /// The length and curvature of the unknown `second` (module doc).
    fn curve(&self, second: f64) -> (f64, f64) {
        match self.freedom {
            Freedom::Length { curvature_per_mm } => (second, curvature_per_mm),
            Freedom::Curvature { length_mm, .. } => (length_mm, second),
        }
    }

    fn evaluate(&self, phi: f64, second: f64) -> Result<Evaluation<W::State>, GeodesicError> {
        let start = self.walker.rotate_about_normal(&self.first, phi)?;
        let (length_mm, curvature_per_mm) = self.curve(second);
        let end = if curvature_per_mm == 0.0 {
            self.walker.trace(&start, length_mm, None)?.end
        } else {
            self.walker
                .trace_curve(&start, length_mm, curvature_per_mm, None)?
                .end
        };
        let end_in_local = self.walker.position_in_local(&self.walker.point_of(&end))?;
        let (residual, rate) = self.walker.offset(&self.target, &end);
        let miss_mm = (end_in_local - self.target_in_local).norm();
        Ok(Evaluation {
            start,
            end,
            residual,
            rate,
            miss_mm,
        })
    }
}

/// Shoot the geodesic from local (x, y) `from_xy_mm` to the surface point above `target_xy_mm`.
/// Without a guess the first direction is the chord to the target projected onto the tangent
/// plane and the first length the chord length.
pub fn shoot(
    surface: &(impl SurfaceModel + ?Sized),
    from_xy_mm: [f64; 2],
    target_xy_mm: [f64; 2],
    guess: Option<ShotGuess>,
    integrator: &Integrator,
    settings: &ShootingSettings,
) -> Result<Shot, GeodesicError> {
    integrator.validate()?;
    shoot_between(
        &ChartWalker::new(surface, *integrator),
        &Point2::from(from_xy_mm),
        &Point2::from(target_xy_mm),
        guess,
        settings,
    )
}

/// Shoot the geodesic of `walker` from `from` to `target` (module doc). Without a guess the
/// first direction is the chord to the target projected onto the tangent plane and the first
/// length the chord length. Where the tolerance cannot be reached, a miss within the walker's
/// [`SurfaceWalker::resolution_mm`] is accepted.
pub fn shoot_between<W: SurfaceWalker + ?Sized>(
    walker: &W,
    from: &W::Point,
    target: &W::Point,
    guess: Option<ShotGuess>,
    settings: &ShootingSettings,
) -> Result<Shot<W::State>, GeodesicError> {
    shoot_curve_between(
        walker,
        from,
        target,
        Freedom::Length {
            curvature_per_mm: 0.0,
        },
        guess,
        settings,
    )
}

/// Shoot the curve of constant geodesic curvature of `walker` from `from` to `target`, solving
/// for the direction and the `freedom`'s unknown (module doc; the length at curvature 0:
/// [`shoot_between`]). A target on the start is accepted for a curved shot with a guess (a
/// closed circle).
pub fn shoot_curve_between<W: SurfaceWalker + ?Sized>(
    walker: &W,
    from: &W::Point,
    target: &W::Point,
    freedom: Freedom,
    guess: Option<ShotGuess>,
    settings: &ShootingSettings,
) -> Result<Shot<W::State>, GeodesicError> {
    let curvature_per_mm = match freedom {
        Freedom::Length { curvature_per_mm } => curvature_per_mm,
        Freedom::Curvature {
            curvature_guess_per_mm,
            ..
        } => curvature_guess_per_mm,
    };
    if !(settings.tolerance_mm.is_finite() && settings.tolerance_mm > 0.0) {
        return Err(GeodesicError::InvalidSetting {
            name: "tolerance_mm".into(),
            value: settings.tolerance_mm,
            accepted: "a finite tolerance > 0 mm".into(),
        });
    }
    let from_in_local = walker.position_in_local(from)?;
    let target_in_local = walker.position_in_local(target)?;
    let chord = target_in_local - from_in_local;
    let curved = curvature_per_mm != 0.0 || matches!(freedom, Freedom::Curvature { .. });
    let closed_curve = curved && guess.is_some();
    if chord.norm() <= settings.tolerance_mm && !closed_curve {
        return Err(GeodesicError::TargetAtStart {
            x_mm: target_in_local.x,
            y_mm: target_in_local.y,
            tolerance_mm: settings.tolerance_mm,
        });
    }
    let guess = match guess {
        Some(guess) => guess,
        None => planar_arc_guess(walker, from, &chord, curvature_per_mm)?,
    };
    if !(guess.length_mm.is_finite() && guess.length_mm > 0.0) {
        return Err(GeodesicError::InvalidLength {
            length_mm: guess.length_mm,
        });
    }
    let problem = Problem {
        walker,
        freedom,
        first: walker.state_from_direction(from, &guess.direction_in_local)?,
        target: *target,
        target_in_local,
    };
    let (mut phi, mut second) = match freedom {
        Freedom::Length { .. } => (0.0, guess.length_mm),
        Freedom::Curvature {
            curvature_guess_per_mm,
            ..
        } => (0.0, curvature_guess_per_mm),
    };
    let mut current = problem.evaluate(phi, second)?;
    let mut iterations = 0;
    let solved = |current: &Evaluation<W::State>, second: f64, iterations: usize| {
        let (length_mm, curvature_per_mm) = problem.curve(second);
        Shot {
            start: current.start,
            length_mm,
            curvature_per_mm,
            end: current.end,
            miss_mm: current.miss_mm,
            iterations,
        }
    };
    for iteration in 0..=settings.max_iterations {
        iterations = iteration;
        if current.miss_mm <= settings.tolerance_mm {
            return Ok(solved(&current, second, iteration));
        }
        if iteration == settings.max_iterations {
            break;
        }
        let Some((next_phi, next_second, next)) = problem.newton_step(phi, second, &current)?
        else {
            break;
        };
        (phi, second, current) = (next_phi, next_second, next);
    }
    if current.miss_mm <= walker.resolution_mm() {
        return Ok(solved(&current, second, iterations));
    }
    Err(GeodesicError::ShootingDidNotConverge {
        target_x_mm: target_in_local.x,
        target_y_mm: target_in_local.y,
        miss_mm: current.miss_mm,
        iterations,
        tolerance_mm: settings.tolerance_mm,
    })
}

/// The first guess of a shot without one: the chord for a geodesic; for a curve, the planar
/// arc of that curvature on the chord (the shorter one), its direction turned from the chord
/// by half its sweep, or the chord where no such arc spans it.
fn planar_arc_guess<W: SurfaceWalker + ?Sized>(
    walker: &W,
    from: &W::Point,
    chord: &Vector3<f64>,
    curvature_per_mm: f64,
) -> Result<ShotGuess, GeodesicError> {
    let chord_mm = chord.norm();
    let half_sine = curvature_per_mm * chord_mm / 2.0;
    if curvature_per_mm == 0.0 || half_sine.abs() >= 1.0 {
        return Ok(ShotGuess {
            direction_in_local: *chord,
            length_mm: chord_mm,
        });
    }
    let half_sweep = half_sine.asin();
    let along_chord = walker.state_from_direction(from, chord)?;
    let turned = walker.rotate_about_normal(&along_chord, -half_sweep)?;
    Ok(ShotGuess {
        direction_in_local: walker.tangent_in_local(&turned)?,
        length_mm: 2.0 * half_sweep / curvature_per_mm,
    })
}
