//! Generates the value references from the one source of the variables.
use std::path::PathBuf;

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    let source = manifest.join("../../modelDescription/variables.toml");
    println!("cargo:rerun-if-changed={}", source.display());
    let vars = pistongap_vars::ModelVariables::load(&source).unwrap_or_else(|e| panic!("{e}"));
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap()).join("variables.rs");
    std::fs::write(out, vars.to_rust()).unwrap();
}
