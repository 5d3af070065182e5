//! Every WGSL program, resolved with the runtime's include resolver, parses, validates and
//! compiles to SPIR-V with naga under every value of each of its overridable constants, all
//! reported at once. (A construct once validated but made naga's SPIR-V writer panic inside
//! wgpu: the backend is part of the check.)

use render::gpu_data::Specialisation;
use render::shaders::{Program, program_source, resolve_source, validate};

/// The specialisations to compile: the defaults, and each constant at each of its values.
fn specialisations(program: Program) -> Vec<naga::back::PipelineConstants> {
    let mut names: Vec<(&str, u32)> = vec![("OUTPUT", 5), ("TONE_MAP", 3), ("ENVIRONMENT", 3)];
    if matches!(program, Program::Btf | Program::Factorised) {
        names.extend(
            Specialisation::SAMPLING
                .iter()
                .map(|n| (*n, if *n == "SPATIAL" { 3 } else { 2 })),
        );
    }
    if program == Program::Factorised {
        let [space, clustered, quantised, basis] = Specialisation::FACTORS;
        names.extend([(space, 4), (clustered, 2), (quantised, 3), (basis, 2)]);
    }
    let mut out = vec![naga::back::PipelineConstants::default()];
    for (name, values) in names {
        for v in 0..values {
            let mut c = naga::back::PipelineConstants::default();
            c.insert(name.to_string(), v as f64);
            out.push(c);
        }
    }
    out
}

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
            render::shaders::CAPABILITIES,
        )
        .validate(&module)
        .expect("validated above");
        let entries: &[&str] = if program.is_screen() {
            &["vs_screen", "fs_main"]
        } else {
            &["vs_main", "fs_main", "fs_inspect"]
        };
        for entry in entries {
            assert!(
                module.entry_points.iter().any(|e| e.name == *entry),
                "{} lacks {entry}",
                program.file()
            );
        }
        for constants in specialisations(program) {
            let spirv = std::panic::catch_unwind(|| {
                let (module, info) = naga::back::pipeline_constants::process_overrides(
                    &module, &info, None, &constants,
                )
                .map_err(|e| e.to_string())?;
                naga::back::spv::write_vec(&module, &info, &Default::default(), None)
                    .map_err(|e| e.to_string())
            });
            match spirv {
                Ok(Ok(words)) => assert!(!words.is_empty()),
                Ok(Err(e)) => failures.push(format!("{} {constants:?}: {e}", program.file())),
                Err(_) => failures.push(format!(
                    "{} {constants:?}: naga's SPIR-V writer panicked",
                    program.file()
                )),
            }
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
