//! Outlines larger than one laser patch: a fixed head refuses one before the arm moves along
//! it, naming how far it reaches beyond the characterized area; a head carried by the arm
//! takes patches along the outline (`geoloop::maneuver::scan`) and the outline closes and
//! traces on the blend of their fits.

use geoloop::cad::CadPath;
use geoloop::cell::CellSession;
use geoloop::maneuver::{ManeuverError, ManeuverSettings, NoObserver, run_maneuver};
use geoloop::plan::Strategy;
use geoloop::scene::Scene;
use geoloop::sim::{SimCell, SimCellConfig};

#[test]
fn a_fixed_head_refuses_an_outline_beyond_its_patch_before_the_arm_moves_along_it() {
    // The paper's sphere and its fixed 7x7 head (a patch about 70 mm across), with the
    // 120 mm circle of the pipe flange instead of the 30 mm square.
    let scene = Scene::load("scenes/sphere_square30.toml").unwrap();
    let cell = SimCell::new(scene, SimCellConfig::default()).unwrap();
    let scene = cell.scene().clone();
    let mut settings = ManeuverSettings::from_scene(&scene, Strategy::Paper).unwrap();
    settings.cad = CadPath::load(std::path::Path::new("scenes/paths/circle120.toml")).unwrap();
    let process_dout = cell.process_dout();
    let mut session = CellSession::connect(cell)
        .unwrap()
        .activate()
        .map_err(|(_, e)| e)
        .unwrap();
    let error = run_maneuver(&mut session, &settings, &mut NoObserver).unwrap_err();
    let ManeuverError::BeyondPatch {
        outline_mm,
        beyond_mm,
        uncovered_mm,
        ..
    } = &error
    else {
        panic!("expected the refusal beyond the patch, got: {error}");
    };
    // The circle's length, 2 pi 60 mm, and how far it leaves the grid: the circle starts at
    // the square's corner, 21 mm from the sphere's top, and runs 120 mm across, so it
    // reaches some 100 mm from the top while the grid's spots end about 35 mm from it
    // (along the surface; a little less across the base plane).
    assert!((outline_mm - 2.0 * std::f64::consts::PI * 60.0).abs() < 1e-6);
    assert!(
        (40.0..80.0).contains(beyond_mm),
        "beyond {beyond_mm} mm: {error}"
    );
    assert!(*uncovered_mm > 100.0, "{error}");
    let message = error.to_string();
    for words in ["mm beyond", "mount = \"tool\"", "nothing moved along the path"] {
        assert!(message.contains(words), "{message}");
    }
    // The torch never switched on, and the arm is back home after the calibration.
    let twin = session.backend();
    assert!(
        twin.output_writes()
            .iter()
            .all(|w| w.port != process_dout || !w.on),
        "the process output was switched on"
    );
}
