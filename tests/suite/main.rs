//! The integration tests, one binary: each file of this folder is a module (one link of the
//! whole tree instead of one per file, the larger part of a cold `cargo test`'s build).
//! Run one file's tests by its module name: `cargo test --test suite job_files`, or one test
//! by its name; `-- --ignored` runs the long ones (`layout_grid`, `csm_diagnosis`,
//! `backend_sensitivity`).

mod accuracy_targets;
mod backend_sensitivity;
mod cell_faults;
mod cell_run_cli;
mod console_browser;
mod csm_diagnosis;
mod error_budget;
mod fanuc_cell;
mod job_files;
mod layout_grid;
mod lrmate_scene;
mod maneuver_bad_input;
mod maneuver_twin;
mod maneuver_twin_mesh;
mod new_scene;
mod plan_cad;
mod plan_cli;
mod plan_geodesic;
mod plan_strategies;
mod record_run;
mod regions_optional;
mod render_backends;
mod render_errors;
mod render_lens;
mod render_png;
mod render_scene;
mod render_shaders;
mod render_shadows;
mod render_spots;
mod render_support;
mod report_cli;
mod rmi_client_errors;
mod rmi_common;
mod rmi_loopback;
mod rmi_refusals;
mod rmi_serve_cli;
mod robot_urdf;
mod scene_validation;
mod serve_cell;
mod serve_support;
mod sim_cell;
mod sweep_bookkeeping;
mod sweep_twin;
mod table_cli;
mod truth_mesh_geodesic;
mod truth_mesh_strategies;
mod truth_scenes;
mod truth_trace_cli;
mod world_laser_camera;
mod world_mesh_files;
mod world_plates;
mod world_sphere;
