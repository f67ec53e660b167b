//! Generates the value references and model bindings from the one source of each FMU's
//! variables.
use std::path::PathBuf;

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap());
    for (source, generated) in [
        ("variables.toml", "variables.rs"),
        ("circuit.toml", "circuit_variables.rs"),
    ] {
        let source = manifest.join("../../modelDescription").join(source);
        println!("cargo:rerun-if-changed={}", source.display());
        let vars = pistongap_vars::ModelVariables::load(&source).unwrap_or_else(|e| panic!("{e}"));
        std::fs::write(out.join(generated), vars.to_rust()).unwrap();
    }
}
