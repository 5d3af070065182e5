//! Every WGSL program, resolved with the runtime's include resolver, parses, validates and
//! compiles to SPIR-V with naga, all reported at once. (A construct once validated but made
//! naga's SPIR-V writer panic inside wgpu: the backend is part of the check.)

use render::shaders::{Program, program_source, resolve_source, validate};

#[test]
fn every_program_validates_and_compiles_to_spirv() {
    let mut failures = Vec::new();
    for program in Program::ALL {
        let result = program_source(program).and_then(|src| validate(program.file(), &src));
        let module = match result {
            Ok(m) => m,
            Err(e) => {
                failures.push(e.to_string());
                continue;
            }
        };
        let info = naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::default(),
        )
        .validate(&module)
        .expect("validated above");
        for entry in ["vs_main", "fs_main"] {
            assert!(
                module.entry_points.iter().any(|e| e.name == entry),
                "{} lacks {entry}",
                program.file()
            );
        }
        let spirv = std::panic::catch_unwind(|| {
            naga::back::spv::write_vec(&module, &info, &Default::default(), None)
        });
        match spirv {
            Ok(Ok(words)) => assert!(!words.is_empty()),
            Ok(Err(e)) => failures.push(format!("{}: SPIR-V: {e}", program.file())),
            Err(_) => failures.push(format!("{}: naga's SPIR-V writer panicked", program.file())),
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn the_resolver_includes_each_file_once_and_reports_unknown_ones() {
    let twice = resolve_source(
        "t.wgsl",
        "#include \"common.wgsl\"\n#include \"common.wgsl\"\n",
    )
    .unwrap();
    assert_eq!(twice.matches("struct Frame {").count(), 1);
    let err = resolve_source("t.wgsl", "#include \"nope.wgsl\"\n").unwrap_err();
    assert!(err.to_string().contains("nope.wgsl"), "{err}");
    let err = validate("broken.wgsl", "fn broken( {").unwrap_err();
    assert!(err.to_string().starts_with("shader broken.wgsl"), "{err}");
}
