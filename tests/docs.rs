//! The reference documentation lists what the code has: every config key (`section.key`) and every
//! column of `states.csv`, `aggregation.csv` and of `analyze`'s tables appears in `docs/reference.md`, in backticks.

use cohpack::commands::analyze::{CONSOLIDATION_COLUMNS, SCATTERING_COLUMNS, STRUCTURE_COLUMNS};
use cohpack::io::config::Config;
use cohpack::io::rundir::{AGGREGATION_COLUMNS, STATE_COLUMNS};

fn reference() -> String {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/reference.md");
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The part of `text` from the heading `from` to the next heading of the same level.
fn section<'a>(text: &'a str, from: &str) -> &'a str {
    let start = text
        .find(from)
        .unwrap_or_else(|| panic!("docs/reference.md has no `{from}`"));
    let level = from.chars().take_while(|c| *c == '#').count();
    let next = format!("\n{} ", "#".repeat(level));
    let rest = &text[start + from.len()..];
    &text[start..start + from.len() + rest.find(&next).unwrap_or(rest.len())]
}

fn missing<'a>(text: &str, names: impl IntoIterator<Item = &'a str>) -> Vec<String> {
    names
        .into_iter()
        .filter(|n| !text.contains(&format!("`{n}`")))
        .map(str::to_string)
        .collect()
}

#[test]
fn every_config_key_is_in_the_reference() {
    let config = Config::default();
    let table: toml::Table = config.to_toml().parse().unwrap();
    let mut keys: Vec<String> = table
        .iter()
        .flat_map(|(section, v)| {
            v.as_table()
                .unwrap()
                .keys()
                .map(move |k| format!("{section}.{k}"))
        })
        .collect();
    keys.extend(config.unset_keys().iter().map(|(k, _)| k.to_string()));
    assert!(keys.len() > 40, "only {} keys found", keys.len());
    let doc = reference();
    let text = section(&doc, "## Config keys");
    let absent = missing(text, keys.iter().map(String::as_str));
    assert!(
        absent.is_empty(),
        "config keys missing from docs/reference.md, \"Config keys\": {absent:?}"
    );
}

#[test]
fn every_column_is_in_the_reference() {
    let doc = reference();
    let outputs = section(&doc, "## Output files");
    let states = &outputs[outputs
        .find("Columns of `states.csv`")
        .expect("docs/reference.md has no \"Columns of `states.csv`\"")..];
    let mut absent = missing(states, STATE_COLUMNS);
    absent.extend(missing(outputs, AGGREGATION_COLUMNS));
    absent.extend(missing(
        outputs,
        STRUCTURE_COLUMNS
            .into_iter()
            .chain(SCATTERING_COLUMNS)
            .chain(CONSOLIDATION_COLUMNS),
    ));
    assert!(
        absent.is_empty(),
        "columns missing from docs/reference.md, \"Output files\": {absent:?}"
    );
}

#[test]
fn a_missing_name_is_seen() {
    assert_eq!(
        missing("`law.mu` and `law.k_n`", ["law.mu", "law.d0"]),
        vec!["law.d0".to_string()]
    );
}
