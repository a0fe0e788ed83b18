//! Every WGSL file in shaders/ parses and validates with naga, without any adapter.

use std::path::Path;

#[test]
fn every_wgsl_file_validates_with_naga() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let mut names = Vec::new();
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "wgsl") {
            let source = std::fs::read_to_string(&path).unwrap();
            let module = naga::front::wgsl::parse_str(&source).unwrap_or_else(|err| {
                panic!("{}: {}", path.display(), err.emit_to_string(&source))
            });
            // Only the capabilities every WebGPU adapter has: no extensions.
            naga::valid::Validator::new(
                naga::valid::ValidationFlags::all(),
                naga::valid::Capabilities::empty(),
            )
            .validate(&module)
            .unwrap_or_else(|err| panic!("{}: {}", path.display(), err.emit_to_string(&source)));
            names.push(path.file_name().unwrap().to_string_lossy().into_owned());
        }
    }
    names.sort();
    assert_eq!(names, ["scene.wgsl", "spot.wgsl"]);
}

#[test]
fn a_broken_shader_is_refused_by_the_same_check() {
    // The check above can fail: a type error is caught by validation, not only parsing.
    let source = "@fragment fn main() -> @location(0) vec4<f32> { return vec3<f32>(1.0); }";
    let result = naga::front::wgsl::parse_str(source).map(|module| {
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::empty(),
        )
        .validate(&module)
        .is_ok()
    });
    assert!(!matches!(result, Ok(true)));
}
