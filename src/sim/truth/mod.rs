//! Ground truth of the twin: what only the evaluator, tests and recordings may read.
//!
//! - [`evaluate`]: the executed tool path (true arm) against the true surface: closure gap,
//!   side lengths, turns, orientation and height errors, trace error and start error
//!   (DESIGN section 8);
//! - [`placement`]: the executed path against the intended one (the true lift of the clicks,
//!   no heading refit): placement error and heading error;
//! - [`exact_surface`]: the analytic workpieces as exact surface models z = f(x, y) in the base
//!   frame (sphere cap, bent plates: cylinder and torus patches), for the ideal path;
//! - [`mesh_geodesic`]: exact polyhedral (straightest) geodesics on triangle meshes, and CAD
//!   paths walked on a mesh as the `naive` strategy walks them on a surface model;
//! - [`mesh_walker`]: that tracer as a `geodesic::SurfaceWalker`, so `naive`, `paper` and
//!   `balanced` run on the true mesh (the ideal path on mesh workpieces);
//! - [`smooth_mesh`]: a mesh workpiece's surface as the smooth graph through its vertices (a
//!   moving least-squares cubic), on which the ideal paths of mesh workpieces run: a mesh's own
//!   geodesics jump at its vertices, and the strategies' Newton steps stall on the jumps;
//! - [`tracker`]: a run judged as an external laser tracker would, from the arm's true motion
//!   and the torch alone (the trace, its sides found geometrically), for `geoloop serve`;
//! - [`parts`]: generated mesh workpieces (ridged panel, pipe elbow) shipped in
//!   `scenes/meshes/`.

pub mod evaluate;
pub mod exact_surface;
pub mod mesh_geodesic;
pub mod mesh_walker;
pub mod oracle;
pub mod parts;
pub mod placement;
pub mod smooth_mesh;
pub mod tracker;
