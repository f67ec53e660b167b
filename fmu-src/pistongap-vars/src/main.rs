//! `pistongap-vars xml <variables.toml> <out.xml> [fmi3]`: writes modelDescription.xml
//! (FMI 2.0, or FMI 3.0 with `fmi3`).
//! `pistongap-vars table <variables.toml>`: prints the Markdown variable table.
//! `pistongap-vars readme <variables.toml> <README.md>`: replaces the table in the README.

use pistongap_vars::ModelVariables;
use std::process::ExitCode;

fn run(args: &[String]) -> Result<(), String> {
    let load = |p: &str| ModelVariables::load(std::path::Path::new(p));
    match args {
        [cmd, toml, out, v] if cmd == "xml" && v == "fmi3" => {
            std::fs::write(out, load(toml)?.to_fmi3_xml()).map_err(|e| format!("{out}: {e}"))
        }
        [cmd, toml, out] if cmd == "xml" => {
            std::fs::write(out, load(toml)?.to_fmi2_xml()).map_err(|e| format!("{out}: {e}"))
        }
        [cmd, toml] if cmd == "table" => {
            print!("{}", load(toml)?.to_markdown_table());
            Ok(())
        }
        [cmd, toml, readme] if cmd == "readme" => {
            let text = std::fs::read_to_string(readme).map_err(|e| format!("{readme}: {e}"))?;
            let updated = pistongap_vars::replace_readme_table(&text, &load(toml)?.to_markdown_table())?;
            std::fs::write(readme, updated).map_err(|e| format!("{readme}: {e}"))
        }
        _ => Err("usage: pistongap-vars xml <variables.toml> <out.xml> | table <variables.toml> | readme <variables.toml> <README.md>".into()),
    }
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("pistongap-vars: {e}");
            ExitCode::FAILURE
        }
    }
}
