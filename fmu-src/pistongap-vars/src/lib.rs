//! The variables of the PistonGap FMU, from their one source `modelDescription/variables.toml`.
//!
//! [`ModelVariables::load`] reads and checks the file; from it come the FMI 2.0
//! modelDescription.xml ([`ModelVariables::to_fmi2_xml`]), the Rust value references of the
//! FMU crate ([`ModelVariables::to_rust`], run by its build script) and the README's variable
//! table ([`ModelVariables::to_markdown_table`]). Nothing else defines a variable.

use quick_xml::Writer;
use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, Event};
use serde::Deserialize;
use std::collections::{BTreeMap, HashSet};
use std::path::Path;

#[derive(Debug, Clone, Deserialize)]
pub struct Model {
    pub name: String,
    pub model_identifier: String,
    pub description: String,
    pub author: String,
    pub version: String,
    pub license: String,
    pub copyright: String,
    pub default_stop_time: f64,
    pub default_step_size: f64,
    /// The Rust types the variables bind to (`params.…`, `inputs.…`, `outputs.…`), paths from
    /// the FMU crate.
    #[serde(default = "gap_params")]
    pub params_type: String,
    #[serde(default = "gap_inputs")]
    pub inputs_type: String,
    #[serde(default = "gap_outputs")]
    pub outputs_type: String,
    /// FMI 2.0's `canInterpolateInputs`: the FMU takes first input derivatives
    /// (`fmi2SetRealInputDerivatives`) and moves its inputs along them over a step.
    #[serde(default)]
    pub can_interpolate_inputs: bool,
}

fn gap_params() -> String {
    "pistongap::Parameters".into()
}
fn gap_inputs() -> String {
    "pistongap::Inputs".into()
}
fn gap_outputs() -> String {
    "pistongap::Outputs".into()
}

#[derive(Debug, Clone, Deserialize)]
pub struct LogCategory {
    pub name: String,
    pub description: String,
}

#[derive(Debug, Clone, Deserialize)]
pub struct DisplayUnit {
    pub name: String,
    pub factor: f64,
    #[serde(default)]
    pub offset: f64,
}

#[derive(Debug, Clone, Deserialize)]
pub struct Unit {
    pub base: BTreeMap<String, i32>,
    #[serde(default)]
    pub display: Vec<DisplayUnit>,
}

#[derive(Debug, Clone, Deserialize)]
pub struct EnumItem {
    pub name: String,
    pub value: i32,
    /// The Rust variant it maps to (in the enumeration's `rust` type).
    pub rust: String,
    pub description: String,
}

#[derive(Debug, Clone, Deserialize)]
pub struct Enumeration {
    /// The Rust type it maps to, a path from the FMU crate.
    pub rust: String,
    pub items: Vec<EnumItem>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub enum Type {
    Real,
    Integer,
    Boolean,
    Enumeration,
    String,
}

/// A start value as written in the TOML: a number, a Boolean or a text.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum Start {
    Bool(bool),
    Number(f64),
    Text(String),
}

impl Start {
    /// The start of a numeric variable (`None` for a text).
    pub fn as_f64(&self) -> Option<f64> {
        match *self {
            Start::Bool(b) => Some(f64::from(u8::from(b))),
            Start::Number(x) => Some(x),
            Start::Text(_) => None,
        }
    }
}

fn real() -> Type {
    Type::Real
}

#[derive(Debug, Clone, Deserialize)]
pub struct Variable {
    pub name: String,
    pub vr: u32,
    #[serde(rename = "type", default = "real")]
    pub kind: Type,
    pub causality: String,
    pub variability: Option<String>,
    pub quantity: Option<String>,
    pub unit: Option<String>,
    pub display: Option<String>,
    pub declared_type: Option<String>,
    /// Where a parameter or input lives in the model binding: `params.<path>` (a field of
    /// `pistongap::Parameters`) or `inputs.<field>` (of `pistongap::Inputs`). String
    /// parameters are kept by the FMU shell itself and have none.
    pub bind: Option<String>,
    pub start: Option<Start>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    pub description: String,
}

impl Variable {
    /// Variability, with FMI's defaults: parameters `fixed`, Real others `continuous`.
    pub fn variability(&self) -> &str {
        match (&self.variability, self.causality.as_str(), self.kind) {
            (Some(v), _, _) => v,
            (None, "parameter", _) => "fixed",
            (None, _, Type::Real) => "continuous",
            (None, _, _) => "discrete",
        }
    }

    /// Name of the SimpleType a Real variable declares.
    pub fn type_name(&self) -> Option<String> {
        match self.kind {
            Type::Real => {
                let q = self.quantity.as_deref()?;
                Some(match &self.display {
                    Some(d) => format!("{q}_{}", d.replace(['/', '.'], "_")),
                    None => q.to_string(),
                })
            }
            Type::Enumeration => self.declared_type.clone(),
            _ => None,
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
pub struct ModelVariables {
    pub model: Model,
    #[serde(rename = "log_category")]
    pub log_categories: Vec<LogCategory>,
    pub units: BTreeMap<String, Unit>,
    #[serde(default)]
    pub enumerations: BTreeMap<String, Enumeration>,
    #[serde(rename = "variable")]
    pub variables: Vec<Variable>,
    /// FNV-1a hash of the source text, the FMU's GUID.
    #[serde(skip)]
    pub guid: String,
}

fn fnv1a(bytes: &[u8], seed: u64) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325 ^ seed, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

impl ModelVariables {
    pub fn load(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        Self::parse(&text)
    }

    pub fn parse(text: &str) -> Result<Self, String> {
        let mut mv: ModelVariables = toml::from_str(text).map_err(|e| e.to_string())?;
        let (a, b) = (
            fnv1a(text.as_bytes(), 0),
            fnv1a(text.as_bytes(), 0x9e37_79b9_7f4a_7c15),
        );
        mv.guid = format!(
            "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
            a >> 32,
            (a >> 16) & 0xffff,
            a & 0xffff,
            b >> 48,
            b & 0xffff_ffff_ffff
        );
        mv.check()?;
        Ok(mv)
    }

    /// Rules the FMI standard and this project's contract impose on the variable list.
    fn check(&self) -> Result<(), String> {
        let mut names = HashSet::new();
        let mut vrs = HashSet::new();
        for v in &self.variables {
            let err = |m: &str| Err(format!("variable {}: {m}", v.name));
            if !names.insert(v.name.as_str()) {
                return err("name used twice");
            }
            if !vrs.insert(v.vr) {
                return err(&format!("value reference {} used twice", v.vr));
            }
            if v.description.trim().is_empty() {
                return err("needs a description");
            }
            let prefixes: &[&str] = match (v.causality.as_str(), v.kind) {
                (_, Type::String) | ("independent", _) => &[],
                ("output", _) => &["outputs."],
                _ => &["params.", "inputs."],
            };
            match &v.bind {
                None if !prefixes.is_empty() => return err("needs `bind`: where it lives"),
                Some(_) if prefixes.is_empty() => {
                    return err("the time and String parameters are kept by the shell: no `bind`");
                }
                Some(b) if !prefixes.iter().any(|p| b.starts_with(p)) => {
                    return err(&format!("bind must start with one of {prefixes:?}"));
                }
                _ => {}
            }
            if !["independent", "input", "output", "parameter"].contains(&v.causality.as_str()) {
                return err("causality must be independent, input, output or parameter");
            }
            let has_start = v.start.is_some();
            if matches!(v.causality.as_str(), "output" | "independent") == has_start {
                return err(
                    "inputs and parameters need a start value, outputs and the independent variable must not have one",
                );
            }
            match v.kind {
                Type::Real => {
                    let unit = v
                        .unit
                        .as_deref()
                        .ok_or(format!("variable {}: Real needs a unit", v.name))?;
                    let Some(u) = self.units.get(unit) else {
                        return err(&format!("unit {unit} is not defined"));
                    };
                    if v.quantity.is_none() {
                        return err("Real needs a quantity");
                    }
                    if let Some(d) = &v.display
                        && !u.display.iter().any(|x| &x.name == d)
                    {
                        return err(&format!("display unit {d} is not defined for {unit}"));
                    }
                }
                Type::Enumeration => {
                    let t = v.declared_type.as_deref().unwrap_or("");
                    if !self.enumerations.contains_key(t) {
                        return err(&format!("enumeration type '{t}' is not defined"));
                    }
                }
                Type::Integer | Type::Boolean => {}
                Type::String => {
                    if v.causality != "parameter" || v.min.is_some() || v.max.is_some() {
                        return err("a String must be a parameter without min or max");
                    }
                }
            }
            match (&v.start, v.kind) {
                (Some(Start::Text(_)), Type::String) | (None, _) => {}
                (Some(Start::Text(_)), _) | (Some(_), Type::String) => {
                    return err("a text start belongs to a String and only there");
                }
                (Some(s), _) => {
                    let x = s.as_f64().expect("numeric start");
                    if v.min.is_some_and(|m| x < m) || v.max.is_some_and(|m| x > m) {
                        return err("start lies outside [min, max]");
                    }
                }
            }
        }
        // All Real SimpleTypes of one name must agree.
        let mut types: BTreeMap<String, (String, String)> = BTreeMap::new();
        for v in self.variables.iter().filter(|v| v.kind == Type::Real) {
            let key = v.type_name().unwrap();
            let val = (v.quantity.clone().unwrap(), v.unit.clone().unwrap());
            if let Some(prev) = types.insert(key.clone(), val.clone())
                && prev != val
            {
                return Err(format!("type {key} is used with two units"));
            }
        }
        Ok(())
    }

    /// Index (1-based, as ModelStructure counts) of each output.
    fn output_indices(&self, variables: &[&Variable]) -> Vec<usize> {
        variables
            .iter()
            .enumerate()
            .filter(|(_, v)| v.causality == "output")
            .map(|(i, _)| i + 1)
            .collect()
    }

    /// The variables of the FMI 2.0 description: all but the independent one. FMI 2.0 defines
    /// `time` implicitly when none is declared, and the FMI Library (libcosim) reports a
    /// declared independent variable without a start value as an error.
    fn fmi2_variables(&self) -> Vec<&Variable> {
        self.variables
            .iter()
            .filter(|v| v.causality != "independent")
            .collect()
    }

    /// An Enumeration variable's description with its items, for FMI 2.0 (where it is an
    /// Integer).
    fn described_items(&self, v: &Variable) -> String {
        let Some(e) = v
            .declared_type
            .as_ref()
            .and_then(|t| self.enumerations.get(t))
        else {
            return v.description.clone();
        };
        let items: Vec<String> = e
            .items
            .iter()
            .map(|it| format!("{} = {}", it.value, it.name))
            .collect();
        format!("{} ({})", v.description, items.join(", "))
    }

    /// The FMI 2.0 co-simulation modelDescription.xml.
    pub fn to_fmi2_xml(&self) -> String {
        let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
        let mut x = Xml { w: &mut w };
        x.decl();
        let m = &self.model;
        let mut root = vec![("fmiVersion", "2.0"), ("guid", self.guid.as_str())];
        root.extend(self.root_attributes());
        root.push(("numberOfEventIndicators", "0"));
        x.start("fmiModelDescription", &root);
        x.empty(
            "CoSimulation",
            &[
                ("modelIdentifier", &m.model_identifier),
                ("needsExecutionTool", "false"),
                ("canHandleVariableCommunicationStepSize", "true"),
                (
                    "canInterpolateInputs",
                    if m.can_interpolate_inputs {
                        "true"
                    } else {
                        "false"
                    },
                ),
                ("maxOutputDerivativeOrder", "0"),
                ("canRunAsynchronuously", "false"),
                ("canBeInstantiatedOnlyOncePerProcess", "false"),
                ("canNotUseMemoryManagementFunctions", "true"),
                ("canGetAndSetFMUstate", "true"),
                ("canSerializeFMUstate", "true"),
                ("providesDirectionalDerivative", "false"),
            ],
        );
        self.write_units(&mut x);
        x.start("TypeDefinitions", &[]);
        let mut seen = HashSet::new();
        for v in self.variables.iter().filter(|v| v.kind == Type::Real) {
            let name = v.type_name().unwrap();
            if seen.insert(name.clone()) {
                x.start("SimpleType", &[("name", &name)]);
                let mut attrs = vec![
                    ("quantity", v.quantity.as_deref().unwrap()),
                    ("unit", v.unit.as_deref().unwrap()),
                ];
                if let Some(d) = &v.display {
                    attrs.push(("displayUnit", d));
                }
                x.empty("Real", &attrs);
                x.end("SimpleType");
            }
        }
        x.end("TypeDefinitions");
        self.write_log_categories_and_experiment(&mut x);
        x.start("ModelVariables", &[]);
        let variables = self.fmi2_variables();
        for v in &variables {
            let vr = v.vr.to_string();
            // Enumerations are Integers in FMI 2.0 (set and got by fmi2SetInteger either
            // way), their items in the description: libcosim ignores FMI 2.0 Enumerations,
            // so that its users could not choose them. FMI 3.0 keeps the Enumerations.
            let description = self.described_items(v);
            x.start(
                "ScalarVariable",
                &[
                    ("name", &v.name),
                    ("valueReference", &vr),
                    ("description", &description),
                    ("causality", &v.causality),
                    ("variability", v.variability()),
                ],
            );
            let mut attrs: Vec<(&str, String)> = Vec::new();
            if let Some(t) = v.type_name().filter(|_| v.kind == Type::Real) {
                attrs.push(("declaredType", t));
            }
            attrs.extend(self.value_attributes(v));
            let attrs: Vec<(&str, &str)> = attrs.iter().map(|(k, v)| (*k, v.as_str())).collect();
            let elem = match v.kind {
                Type::Real => "Real",
                Type::Integer | Type::Enumeration => "Integer",
                Type::Boolean => "Boolean",
                Type::String => "String",
            };
            x.empty(elem, &attrs);
            x.end("ScalarVariable");
        }
        x.end("ModelVariables");
        x.start("ModelStructure", &[]);
        for section in ["Outputs", "InitialUnknowns"] {
            x.start(section, &[]);
            for i in self.output_indices(&variables) {
                x.empty("Unknown", &[("index", &i.to_string())]);
            }
            x.end(section);
        }
        x.end("ModelStructure");
        x.end("fmiModelDescription");
        let mut s = String::from_utf8(w.into_inner()).expect("UTF-8");
        s.push('\n');
        s
    }

    /// The FMI 3.0 co-simulation modelDescription.xml (same variables, units and types).
    pub fn to_fmi3_xml(&self) -> String {
        let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
        let mut x = Xml { w: &mut w };
        x.decl();
        let m = &self.model;
        let mut root = vec![
            ("fmiVersion", "3.0"),
            ("instantiationToken", self.guid.as_str()),
        ];
        root.extend(self.root_attributes());
        x.start("fmiModelDescription", &root);
        x.empty(
            "CoSimulation",
            &[
                ("modelIdentifier", &m.model_identifier),
                ("needsExecutionTool", "false"),
                ("canBeInstantiatedOnlyOncePerProcess", "false"),
                ("canGetAndSetFMUState", "true"),
                ("canSerializeFMUState", "true"),
                ("providesDirectionalDerivatives", "false"),
                ("providesAdjointDerivatives", "false"),
                ("providesPerElementDependencies", "false"),
                ("canHandleVariableCommunicationStepSize", "true"),
                ("maxOutputDerivativeOrder", "0"),
                ("providesIntermediateUpdate", "false"),
                ("mightReturnEarlyFromDoStep", "false"),
                ("canReturnEarlyAfterIntermediateUpdate", "false"),
                ("hasEventMode", "false"),
                ("providesEvaluateDiscreteStates", "false"),
            ],
        );
        self.write_units(&mut x);
        x.start("TypeDefinitions", &[]);
        let mut seen = HashSet::new();
        for v in self.variables.iter().filter(|v| v.kind == Type::Real) {
            let name = v.type_name().unwrap();
            if seen.insert(name.clone()) {
                let mut attrs = vec![
                    ("name", name.as_str()),
                    ("quantity", v.quantity.as_deref().unwrap()),
                    ("unit", v.unit.as_deref().unwrap()),
                ];
                if let Some(d) = &v.display {
                    attrs.push(("displayUnit", d));
                }
                x.empty("Float64Type", &attrs);
            }
        }
        for (name, e) in &self.enumerations {
            x.start("EnumerationType", &[("name", name)]);
            write_enum_items(&mut x, e);
            x.end("EnumerationType");
        }
        x.end("TypeDefinitions");
        self.write_log_categories_and_experiment(&mut x);
        x.start("ModelVariables", &[]);
        for v in &self.variables {
            let mut attrs: Vec<(&str, String)> = vec![
                ("name", v.name.clone()),
                ("valueReference", v.vr.to_string()),
                ("description", v.description.clone()),
                ("causality", v.causality.clone()),
                ("variability", v.variability().to_string()),
            ];
            if let Some(t) = v.type_name() {
                attrs.push(("declaredType", t));
            }
            attrs.extend(self.value_attributes(v));
            let attrs: Vec<(&str, &str)> = attrs.iter().map(|(k, v)| (*k, v.as_str())).collect();
            let elem = match v.kind {
                Type::Real => "Float64",
                Type::Integer => "Int32",
                Type::Boolean => "Boolean",
                Type::Enumeration => "Enumeration",
                Type::String => "String",
            };
            if let Some(Start::Text(text)) = &v.start {
                // FMI 3.0 gives a String's start as a child element.
                let attrs: Vec<(&str, &str)> =
                    attrs.into_iter().filter(|(k, _)| *k != "start").collect();
                x.start(elem, &attrs);
                x.empty("Start", &[("value", text)]);
                x.end(elem);
            } else {
                x.empty(elem, &attrs);
            }
        }
        x.end("ModelVariables");
        x.start("ModelStructure", &[]);
        for section in ["Output", "InitialUnknown"] {
            for v in self.variables.iter().filter(|v| v.causality == "output") {
                x.empty(section, &[("valueReference", &v.vr.to_string())]);
            }
        }
        x.end("ModelStructure");
        x.end("fmiModelDescription");
        let mut s = String::from_utf8(w.into_inner()).expect("UTF-8");
        s.push('\n');
        s
    }

    /// The attributes of `fmiModelDescription` that FMI 2.0 and 3.0 share.
    fn root_attributes(&self) -> Vec<(&'static str, &str)> {
        let m = &self.model;
        vec![
            ("modelName", m.name.as_str()),
            ("description", m.description.as_str()),
            ("author", m.author.as_str()),
            ("version", m.version.as_str()),
            ("copyright", m.copyright.as_str()),
            ("license", m.license.as_str()),
            (
                "generationTool",
                concat!("pistongap-vars ", env!("CARGO_PKG_VERSION")),
            ),
            ("variableNamingConvention", "flat"),
        ]
    }

    /// `start`, `min` and `max` as FMI writes them for the variable's type.
    fn value_attributes(&self, v: &Variable) -> Vec<(&'static str, String)> {
        let mut attrs = Vec::new();
        if let Some(s) = &v.start {
            let start = match (v.kind, s) {
                (_, Start::Text(t)) => t.clone(),
                (Type::Boolean, Start::Bool(b)) => b.to_string(),
                (Type::Real, _) => fmt(s.as_f64().unwrap_or(0.0)),
                _ => (s.as_f64().unwrap_or(0.0) as i64).to_string(),
            };
            attrs.push(("start", start));
        }
        let int_like = matches!(v.kind, Type::Integer | Type::Enumeration);
        for (key, val) in [("min", v.min), ("max", v.max)] {
            if let Some(val) = val {
                attrs.push((
                    key,
                    if int_like {
                        (val as i64).to_string()
                    } else {
                        fmt(val)
                    },
                ));
            }
        }
        attrs
    }

    fn write_units(&self, x: &mut Xml) {
        x.start("UnitDefinitions", &[]);
        for (name, u) in &self.units {
            x.start("Unit", &[("name", name)]);
            let base: Vec<(String, String)> = u
                .base
                .iter()
                .map(|(k, v)| (k.clone(), v.to_string()))
                .collect();
            let base: Vec<(&str, &str)> =
                base.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
            x.empty("BaseUnit", &base);
            for d in &u.display {
                let (f, o) = (fmt(d.factor), fmt(d.offset));
                x.empty(
                    "DisplayUnit",
                    &[("name", &d.name), ("factor", &f), ("offset", &o)],
                );
            }
            x.end("Unit");
        }
        x.end("UnitDefinitions");
    }

    fn write_log_categories_and_experiment(&self, x: &mut Xml) {
        x.start("LogCategories", &[]);
        for c in &self.log_categories {
            x.empty(
                "Category",
                &[("name", &c.name), ("description", &c.description)],
            );
        }
        x.end("LogCategories");
        let (stop, step) = (
            fmt(self.model.default_stop_time),
            fmt(self.model.default_step_size),
        );
        x.empty(
            "DefaultExperiment",
            &[("startTime", "0"), ("stopTime", &stop), ("stepSize", &step)],
        );
    }

    /// Rust source for the FMU crate: GUID, the `Var` enum and the variable table.
    pub fn to_rust(&self) -> String {
        let mut s = String::new();
        s.push_str(
            "// Generated by pistongap-vars from modelDescription/variables.toml. Do not edit.\n\n",
        );
        s.push_str(&format!("pub const GUID: &str = {:?};\n", self.guid));
        s.push_str(&format!(
            "pub const MODEL_IDENTIFIER: &str = {:?};\n",
            self.model.model_identifier
        ));
        s.push_str(&format!(
            "pub const LOG_CATEGORIES: [&str; {}] = [{}];\n\n",
            self.log_categories.len(),
            self.log_categories
                .iter()
                .map(|c| format!("{:?}", c.name))
                .collect::<Vec<_>>()
                .join(", ")
        ));
        s.push_str(
            "/// Every variable of the FMU, one variant each, named as in modelDescription.xml.\n",
        );
        s.push_str("#[allow(non_camel_case_types)]\n#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]\npub enum Var {\n");
        for v in &self.variables {
            s.push_str(&format!("    /// {}\n    {},\n", v.description, v.name));
        }
        s.push_str("}\n\n");
        s.push_str("/// The variables in modelDescription.xml order.\npub const VARIABLES: &[VarInfo] = &[\n");
        let opt = |x: Option<f64>| match x {
            Some(v) => format!("Some({v:?})"),
            None => "None".into(),
        };
        for v in &self.variables {
            let causality = match v.causality.as_str() {
                "independent" => "Independent",
                "input" => "Input",
                "output" => "Output",
                _ => "Parameter",
            };
            let variability = match v.variability() {
                "fixed" => "Fixed",
                "tunable" => "Tunable",
                "discrete" => "Discrete",
                _ => "Continuous",
            };
            s.push_str(&format!(
                "    VarInfo {{ var: Var::{n}, name: {n:?}, vr: {vr}, kind: Kind::{kind:?}, causality: Causality::{causality}, variability: Variability::{variability}, start: {start}, min: {min}, max: {max} }},\n",
                n = v.name,
                vr = v.vr,
                kind = v.kind,
                start = opt(v.start.as_ref().and_then(Start::as_f64)),
                min = opt(v.min),
                max = opt(v.max),
            ));
        }
        s.push_str("];\n\n");
        s.push_str("/// The variable of a value reference.\npub fn lookup(vr: u32) -> Option<&'static VarInfo> {\n    match vr {\n");
        for (i, v) in self.variables.iter().enumerate() {
            s.push_str(&format!("        {} => Some(&VARIABLES[{i}]),\n", v.vr));
        }
        s.push_str("        _ => None,\n    }\n}\n\n");
        s.push_str(&self.binding_rust());
        s
    }

    /// Which parameters a map of the map mode must have been made with: those of the physics,
    /// not the numerics (`params.numerics`), the sensors, the output settings, the start angle,
    /// the accepted swash range and the mode itself, which do not change the settled curves.
    fn map_checked_rust(&self) -> String {
        const NOT: [&str; 6] = [
            "params.numerics.",
            "params.sensors.",
            "params.fields_every",
            "params.phi0",
            "params.beta_max",
            "params.model_mode",
        ];
        let mut s = String::from(
            "/// Whether a map of the map mode must have been made with this parameter's value.\n\
             pub fn map_checked(var: Var) -> bool {\n    matches!(\n        var,\n",
        );
        let names: Vec<String> = self
            .variables
            .iter()
            .filter(|v| v.causality == "parameter")
            .filter_map(|v| v.bind.as_ref().map(|b| (v, b)))
            .filter(|(_, b)| b.starts_with("params.") && !NOT.iter().any(|n| b.starts_with(n)))
            .map(|(v, _)| format!("Var::{}", v.name))
            .collect();
        if names.is_empty() {
            return "/// Whether a map of the map mode must have been made with this parameter's value.\n\
                    pub fn map_checked(_var: Var) -> bool {\n    false\n}\n\n"
                .into();
        }
        s.push_str(&format!(
            "        {}\n    )\n}}\n\n",
            names.join("\n            | ")
        ));
        s
    }

    /// The model binding: the storage of every parameter and input, and the FMI values of
    /// the enumerations' Rust types.
    fn binding_rust(&self) -> String {
        let mut s = String::from(
            "/// The storage of a parameter or input in the model binding (`None`: an output, the\n\
             /// time, or a String parameter, which the shell keeps).\n\
             pub fn slot<'a>(\n    var: Var,\n    params: &'a mut PARAMS,\n    \
             inputs: &'a mut INPUTS,\n) -> Option<Slot<'a>> {\n    match var {\n",
        )
        .replace("PARAMS", &self.model.params_type)
        .replace("INPUTS", &self.model.inputs_type);
        for v in &self.variables {
            let Some(bind) = v.bind.as_ref().filter(|b| !b.starts_with("outputs.")) else {
                continue;
            };
            let slot = match v.kind {
                Type::Real => "Real",
                Type::Integer => "Count",
                Type::Boolean => "Bool",
                Type::Enumeration => "Enum",
                Type::String => continue,
            };
            s.push_str(&format!(
                "        Var::{} => Some(Slot::{slot}(&mut {bind})),\n",
                v.name
            ));
        }
        s.push_str("        _ => None,\n    }\n}\n\n");
        s.push_str(&self.map_checked_rust());
        s.push_str(&format!(
            "/// The value of an output (`None`: not an output).\n\
             pub fn output(var: Var, outputs: &{}) -> Option<f64> {{\n    match var {{\n",
            self.model.outputs_type
        ));
        for v in &self.variables {
            if let Some(field) = v.bind.as_ref().and_then(|b| b.strip_prefix("outputs.")) {
                s.push_str(&format!(
                    "        Var::{} => Some(outputs.{field}),\n",
                    v.name
                ));
            }
        }
        s.push_str("        _ => None,\n    }\n}\n\n");
        if self.enumerations.is_empty() {
            s.push_str(
                "/// The value of an Enumeration variable's item, by the item's name (none here).\n\
                 pub fn enumeration_value(_var: Var, _item: &str) -> Option<i32> {\n    None\n}\n",
            );
            return s;
        }
        s.push_str(
            "/// The value of an Enumeration variable's item, by the item's name.\n\
             pub fn enumeration_value(var: Var, item: &str) -> Option<i32> {\n    match (var, item) {\n",
        );
        for v in &self.variables {
            let Some(e) = v
                .declared_type
                .as_ref()
                .and_then(|t| self.enumerations.get(t))
            else {
                continue;
            };
            for it in &e.items {
                s.push_str(&format!(
                    "        (Var::{}, {:?}) => Some({}),\n",
                    v.name, it.name, it.value
                ));
            }
        }
        s.push_str("        _ => None,\n    }\n}\n");
        for (name, e) in &self.enumerations {
            s.push_str(&format!(
                "\n/// FMI values of `{name}`.\nimpl EnumSlot for {} {{\n    fn get(&self) -> i32 {{\n        match self {{\n",
                e.rust
            ));
            for it in &e.items {
                s.push_str(&format!("            Self::{} => {},\n", it.rust, it.value));
            }
            s.push_str("        }\n    }\n\n    fn set(&mut self, value: i32) -> bool {\n        *self = match value {\n");
            for it in &e.items {
                s.push_str(&format!("            {} => Self::{},\n", it.value, it.rust));
            }
            s.push_str("            _ => return false,\n        };\n        true\n    }\n}\n");
        }
        s
    }

    /// The README's variable table (Markdown).
    pub fn to_markdown_table(&self) -> String {
        let mut s = String::from(
            "| name | causality | variability | type | unit (display) | start | min | max | description |\n",
        );
        s.push_str("|---|---|---|---|---|---|---|---|---|\n");
        let num = |x: Option<f64>| x.map(fmt).unwrap_or_default();
        for v in &self.variables {
            let unit = match (&v.unit, &v.display) {
                (Some(u), Some(d)) => format!("{u} ({d})"),
                (Some(u), None) => u.clone(),
                _ => v.declared_type.clone().unwrap_or_default(),
            };
            let start = match &v.start {
                Some(Start::Bool(b)) => b.to_string(),
                Some(Start::Number(x)) => fmt(*x),
                Some(Start::Text(t)) => format!("\"{t}\""),
                None => String::new(),
            };
            s.push_str(&format!(
                "| `{}` | {} | {} | {:?} | {} | {} | {} | {} | {} |\n",
                v.name,
                v.causality,
                v.variability(),
                v.kind,
                unit,
                start,
                num(v.min),
                num(v.max),
                v.description.replace('|', "\\|")
            ));
        }
        s
    }
}

fn write_enum_items(x: &mut Xml, e: &Enumeration) {
    for it in &e.items {
        let value = it.value.to_string();
        x.empty(
            "Item",
            &[
                ("name", &it.name),
                ("value", &value),
                ("description", &it.description),
            ],
        );
    }
}

/// Markers around the generated table in README.md.
pub const README_BEGIN: &str =
    "<!-- variables:begin (generated by pistongap-vars from modelDescription/variables.toml) -->";
pub const README_END: &str = "<!-- variables:end -->";

/// Replaces the text between the README markers with `table`.
pub fn replace_readme_table(readme: &str, table: &str) -> Result<String, String> {
    let a = readme
        .find(README_BEGIN)
        .ok_or("README has no variables:begin marker")?;
    let b = readme
        .find(README_END)
        .ok_or("README has no variables:end marker")?;
    Ok(format!(
        "{}{README_BEGIN}\n{table}{}",
        &readme[..a],
        &readme[b..]
    ))
}

/// Shortest decimal that reads back as the same `f64`.
pub fn fmt(x: f64) -> String {
    let s = format!("{x:?}");
    s.strip_suffix(".0").map(str::to_string).unwrap_or(s)
}

struct Xml<'a> {
    w: &'a mut Writer<Vec<u8>>,
}

impl Xml<'_> {
    fn decl(&mut self) {
        self.w
            .write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))
            .expect("write");
    }
    fn elem<'b>(name: &'b str, attrs: &[(&str, &str)]) -> BytesStart<'b> {
        let mut e = BytesStart::new(name);
        for a in attrs {
            e.push_attribute(*a);
        }
        e
    }
    fn start(&mut self, name: &str, attrs: &[(&str, &str)]) {
        self.w
            .write_event(Event::Start(Self::elem(name, attrs)))
            .expect("write");
    }
    fn empty(&mut self, name: &str, attrs: &[(&str, &str)]) {
        self.w
            .write_event(Event::Empty(Self::elem(name, attrs)))
            .expect("write");
    }
    fn end(&mut self, name: &str) {
        self.w
            .write_event(Event::End(BytesEnd::new(name)))
            .expect("write");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn source() -> ModelVariables {
        ModelVariables::load(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../modelDescription/variables.toml"),
        )
        .unwrap()
    }

    #[test]
    fn contract_variables_of_fmi_md_are_present_with_their_units() {
        let mv = source();
        let find = |n: &str| {
            mv.variables
                .iter()
                .find(|v| v.name == n)
                .unwrap_or_else(|| panic!("{n} missing"))
        };
        for (name, causality, unit) in [
            ("shaft_speed", "input", "rad/s"),
            ("p_DC", "input", "Pa"),
            ("swash_angle", "input", "rad"),
            ("F_friction", "output", "N"),
            ("M_friction", "output", "N.m"),
            ("Q_leak", "output", "m3/s"),
            ("P_loss", "output", "W"),
            ("P_loss_mech", "output", "W"),
            ("P_loss_vol", "output", "W"),
            ("Q_leak_mean", "output", "m3/s"),
            ("P_loss_mean", "output", "W"),
            ("F_friction_mean", "output", "N"),
            ("V_leak", "output", "m3"),
            ("E_loss", "output", "J"),
            ("h_min_film", "output", "m"),
            ("p_max_film", "output", "Pa"),
            ("e_DC_x", "output", "m"),
            ("e_DC_y", "output", "m"),
            ("e_case_x", "output", "m"),
            ("e_case_y", "output", "m"),
            ("F_correction_ratio", "output", "1"),
            ("shaft_angle", "output", "rad"),
            ("p_case", "parameter", "Pa"),
            ("p_cav", "parameter", "Pa"),
            ("mu_const", "parameter", "Pa.s"),
            ("rho_const", "parameter", "kg/m3"),
            ("K_const", "parameter", "Pa"),
        ] {
            let v = find(name);
            assert_eq!(
                (v.causality.as_str(), v.unit.as_deref()),
                (causality, Some(unit)),
                "{name}"
            );
        }
        assert_eq!(find("fluid_model").kind, Type::Enumeration);
    }

    #[test]
    fn xml_parses_back_to_the_source() {
        let mv = source();
        let xml = mv.to_fmi2_xml();
        let mut reader = quick_xml::Reader::from_str(&xml);
        let mut found = Vec::new();
        loop {
            match reader.read_event().unwrap() {
                Event::Start(e) if e.name().as_ref() == "ScalarVariable" => {
                    let get = |k: &str| {
                        e.attributes()
                            .flatten()
                            .find(|a| a.key.as_ref() == k)
                            .map(|a| a.value.to_string())
                    };
                    found.push((
                        get("name").unwrap(),
                        get("valueReference").unwrap().parse::<u32>().unwrap(),
                        get("causality").unwrap(),
                    ));
                }
                Event::Eof => break,
                _ => {}
            }
        }
        // Every variable but the implicit time.
        let expected: Vec<_> = mv
            .variables
            .iter()
            .filter(|v| v.causality != "independent")
            .map(|v| (v.name.clone(), v.vr, v.causality.clone()))
            .collect();
        assert_eq!(found, expected);
        // Enumerations are Integers with their items described.
        assert!(!xml.contains("<Enumeration"));
        assert!(xml.contains("(1 = constant, 2 = roelands, 3 = tabulated)"));
        assert!(mv.to_fmi3_xml().contains("<Enumeration"));
    }

    #[test]
    fn bad_sources_are_refused() {
        let text = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../modelDescription/variables.toml"),
        )
        .unwrap();
        let twice = text.replace("vr = 2\n", "vr = 1\n");
        assert!(
            ModelVariables::parse(&twice)
                .unwrap_err()
                .contains("used twice")
        );
        let no_unit = text.replace("unit = \"rad/s\"\ndisplay = \"rpm\"", "unit = \"furlong\"");
        assert!(
            ModelVariables::parse(&no_unit)
                .unwrap_err()
                .contains("not defined")
        );
    }

    #[test]
    fn the_circuit_source_generates_and_its_table_is_the_generated_one() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../");
        let mv = ModelVariables::load(&root.join("modelDescription/circuit.toml")).unwrap();
        assert_ne!(mv.guid, source().guid);
        assert_eq!(
            mv.log_categories
                .iter()
                .map(|c| &c.name)
                .collect::<Vec<_>>(),
            source()
                .log_categories
                .iter()
                .map(|c| &c.name)
                .collect::<Vec<_>>(),
            "the shell's log categories are the same for every model"
        );
        assert!(
            mv.to_rust()
                .contains("params: &'a mut pistongap::circuit::CircuitParams")
        );
        let doc = std::fs::read_to_string(root.join("docs/circuit-variables.md")).unwrap();
        assert!(
            doc == replace_readme_table(&doc, &mv.to_markdown_table()).unwrap(),
            "docs/circuit-variables.md is stale: run `cargo run -p pistongap-vars -- readme modelDescription/circuit.toml docs/circuit-variables.md`"
        );
    }

    #[test]
    fn readme_table_is_the_generated_one() {
        let mv = source();
        let readme = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/variables.md"),
        )
        .unwrap();
        let expected = replace_readme_table(&readme, &mv.to_markdown_table()).unwrap();
        assert!(
            readme == expected,
            "docs/variables.md is stale: run `cargo run -p pistongap-vars -- readme modelDescription/variables.toml docs/variables.md`"
        );
    }
}
