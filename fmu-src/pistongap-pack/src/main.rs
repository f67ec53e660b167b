//! `pistongap-pack <variables.toml> <library.so> <out.fmu> [fmi3]`: writes an FMI 2.0 FMU
//! (`binaries/linux64/`) or, with `fmi3`, an FMI 3.0 FMU (`binaries/x86_64-linux/`), with
//! `modelDescription.xml`, the library `<modelIdentifier>.so` and `documentation/` (the
//! variable table). Paths inside the archive are relative, with forward slashes. The one
//! library exports both the fmi2 and the fmi3 functions.

use pistongap_vars::ModelVariables;
use std::io::Write;
use std::path::Path;
use std::process::ExitCode;
use zip::write::SimpleFileOptions;

fn html_table(mv: &ModelVariables) -> String {
    let esc = |s: &str| {
        s.replace('&', "&amp;")
            .replace('<', "&lt;")
            .replace('>', "&gt;")
    };
    let mut rows = String::new();
    for line in mv.to_markdown_table().lines().skip(2) {
        let cells: Vec<&str> = line.trim_matches('|').split(" | ").collect();
        rows.push_str("<tr>");
        for c in cells {
            rows.push_str(&format!("<td>{}</td>", esc(c.trim().trim_matches('`'))));
        }
        rows.push_str("</tr>\n");
    }
    format!(
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{name}</title></head><body>\n<h1>{name} {version}</h1>\n<p>{desc}</p>\n<table border=\"1\">\n<tr><th>name</th><th>causality</th><th>variability</th><th>type</th><th>unit (display)</th><th>start</th><th>min</th><th>max</th><th>description</th></tr>\n{rows}</table>\n</body></html>\n",
        name = esc(&mv.model.name),
        version = esc(&mv.model.version),
        desc = esc(&mv.model.description),
    )
}

/// FMI version of the FMU to write.
#[derive(Clone, Copy, PartialEq)]
enum Fmi {
    V2,
    V3,
}

fn run(vars: &Path, lib: &Path, out: &Path, version: Fmi) -> Result<(), String> {
    let mv = ModelVariables::load(vars)?;
    let library = std::fs::read(lib).map_err(|e| format!("{}: {e}", lib.display()))?;
    if let Some(dir) = out.parent() {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    let file = std::fs::File::create(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    let (xml, platform) = match version {
        Fmi::V2 => (mv.to_fmi2_xml(), "linux64"),
        Fmi::V3 => (mv.to_fmi3_xml(), "x86_64-linux"),
    };
    let entries: [(String, Vec<u8>); 4] = [
        ("modelDescription.xml".into(), xml.into_bytes()),
        (
            format!("binaries/{platform}/{}.so", mv.model.model_identifier),
            library,
        ),
        (
            "documentation/index.html".into(),
            html_table(&mv).into_bytes(),
        ),
        (
            "documentation/variables.md".into(),
            mv.to_markdown_table().into_bytes(),
        ),
    ];
    for (name, bytes) in entries {
        zip.start_file(name.as_str(), opts)
            .map_err(|e| format!("{name}: {e}"))?;
        zip.write_all(&bytes).map_err(|e| format!("{name}: {e}"))?;
    }
    zip.finish()
        .map_err(|e| format!("{}: {e}", out.display()))?;
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (vars, lib, out, version) = match args.as_slice() {
        [vars, lib, out] => (vars, lib, out, Fmi::V2),
        [vars, lib, out, v] if v == "fmi3" => (vars, lib, out, Fmi::V3),
        _ => {
            eprintln!("usage: pistongap-pack <variables.toml> <library.so> <out.fmu> [fmi3]");
            return ExitCode::FAILURE;
        }
    };
    match run(Path::new(vars), Path::new(lib), Path::new(out), version) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("pistongap-pack: {e}");
            ExitCode::FAILURE
        }
    }
}
