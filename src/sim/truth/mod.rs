//! Ground truth of the twin on any workpiece mesh.
//!
//! - [`mesh_geodesic`]: exact polyhedral (straightest) geodesics on triangle meshes, and CAD
//!   paths walked on a mesh as the `naive` strategy walks them on a surface model;
//! - [`parts`]: generated mesh workpieces (ridged panel, pipe elbow) shipped in
//!   `scenes/meshes/`.

pub mod mesh_geodesic;
pub mod parts;
