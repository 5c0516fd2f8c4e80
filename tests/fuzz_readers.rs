//! Fuzzing the readers of untrusted input (proptest): random, mutated and truncated config TOML and
//! snapshot JSON. A reader returns a value or an error, never panics; a config it accepts is valid and
//! round-trips; a snapshot it accepts is consistent, finite, and can be set up for the dynamics
//! (neighbour list and forces) without a panic.

use cohpack::dynamics::{DynamicsParams, Integrator};
use cohpack::io::config::Config;
use cohpack::io::snapshot::{self, SnapshotData};
use cohpack::model::LawParams;
use proptest::prelude::*;

/// Every key of a config, as `section.key`.
fn keys() -> Vec<String> {
    let table = toml::Table::try_from(Config::default()).unwrap();
    let mut out = Vec::new();
    for (section, value) in &table {
        if let toml::Value::Table(t) = value {
            out.extend(t.keys().map(|k| format!("{section}.{k}")));
        }
    }
    out
}

const VALID_CONFIG: &str = "[sample]\nn = 30\nseed = 7\n\n[law]\nmu_r = 0.005\nk_n = 1e5\n\n\
                            [protocol]\nfinal_pressure = 0.1\nunload_to = 0.02\n";

/// A value as TOML text: numbers of every kind (non-finite, huge, negative, integers), strings,
/// booleans, arrays, tables, and garbage.
fn toml_value() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<f64>().prop_map(|x| format!("{x:?}")),
        prop_oneof![Just("nan"), Just("inf"), Just("-inf"), Just("+nan")].prop_map(String::from),
        any::<i64>().prop_map(|x| x.to_string()),
        (-3i32..3).prop_map(|x| format!("1e{}", x * 200)),
        any::<bool>().prop_map(|b| b.to_string()),
        "[a-z\"\\[\\]{}=., 0-9]{0,12}",
        Just("\"static\"".to_string()),
        Just("[1, 2]".to_string()),
        Just("{ a = 1 }".to_string()),
    ]
}

fn check_config(text: &str, overrides: &[String]) {
    if let Ok(c) = Config::from_toml(text, "fuzz.toml", overrides) {
        c.validate().expect("an accepted config is valid");
        let again = Config::from_toml(&c.to_toml(), "round trip", &[]).expect("round trip");
        assert_eq!(again, c);
    }
}

fn valid_snapshot() -> Vec<u8> {
    let law = LawParams::paper(0.005);
    let mut rng = rand_pcg::Pcg64::new(3, 0);
    let mut p =
        cohpack::protocol::gas::granular_gas(12, 0.36, 0.05, law.range(), &mut rng).unwrap();
    p.contacts.push(cohpack::model::Contact {
        i: 1,
        j: 4,
        history: cohpack::model::law::ContactHistory {
            tangential_force: 0.25,
            rolling_moment: -1e-3,
        },
    });
    serde_json::to_vec(&SnapshotData::from_packing(&p)).unwrap()
}

/// Read a snapshot from bytes as `snapshot::load` does; an accepted one must set up for the dynamics.
fn check_snapshot(bytes: &[u8]) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.json");
    std::fs::write(&path, bytes).unwrap();
    match snapshot::load(&path) {
        Err(e) => assert!(e.to_string().contains("s.json"), "{e}"),
        Ok(mut p) => {
            assert!(p.is_finite());
            let n = p.len();
            assert!(p.position.len() == n && p.velocity.len() == n && p.rotation.len() == n);
            // Setting up may refuse the packing (a cell too small for the list), never panic.
            let _ = Integrator::new(LawParams::paper(0.005), DynamicsParams::default(), &mut p);
        }
    }
}

/// One mutation of a byte string: delete, insert or replace a byte, or cut it short.
fn mutate(mut bytes: Vec<u8>, ops: &[(u8, usize, u8)]) -> Vec<u8> {
    for &(kind, at, byte) in ops {
        if bytes.is_empty() {
            break;
        }
        let at = at % bytes.len();
        match kind % 4 {
            0 => {
                bytes.remove(at);
            }
            1 => bytes.insert(at, byte),
            2 => bytes[at] = byte,
            _ => bytes.truncate(at),
        }
    }
    bytes
}

/// Bytes that matter to TOML and JSON, or any byte.
fn interesting_byte() -> impl Strategy<Value = u8> {
    prop_oneof![
        proptest::sample::select(b"0123456789.-+eE[]{}\",:=\n tfnaiul".to_vec()),
        any::<u8>(),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn any_text_is_read_or_refused_as_a_config(text in "\\PC{0,200}") {
        check_config(&text, &[]);
    }

    #[test]
    fn any_value_of_any_key_is_read_or_refused(
        picks in proptest::collection::vec((0usize..1000, toml_value()), 1..4)
    ) {
        let keys = keys();
        let mut text = String::new();
        let mut overrides = Vec::new();
        for (k, (pick, value)) in picks.iter().enumerate() {
            let key = &keys[pick % keys.len()];
            let (section, name) = key.split_once('.').unwrap();
            if k % 2 == 0 {
                text.push_str(&format!("[{section}]\n{name} = {value}\n"));
            } else {
                overrides.push(format!("{key}={value}"));
            }
        }
        check_config(&text, &overrides);
    }

    #[test]
    fn a_mutated_or_truncated_config_is_read_or_refused(
        ops in proptest::collection::vec((any::<u8>(), any::<usize>(), interesting_byte()), 1..6)
    ) {
        let bytes = mutate(VALID_CONFIG.as_bytes().to_vec(), &ops);
        check_config(&String::from_utf8_lossy(&bytes), &[]);
    }

    #[test]
    fn a_mutated_or_truncated_snapshot_is_read_or_refused(
        ops in proptest::collection::vec((any::<u8>(), any::<usize>(), interesting_byte()), 1..6)
    ) {
        check_snapshot(&mutate(valid_snapshot(), &ops));
    }

    #[test]
    fn a_snapshot_with_arbitrary_numbers_is_read_or_refused(
        cell in proptest::array::uniform2(prop_oneof![any::<f64>(), 0.0f64..20.0, Just(1e300)]),
        radius in prop_oneof![any::<f64>(), 0.0f64..3.0, Just(1e-300)],
        position in prop_oneof![any::<f64>(), -2.0f64..2.0, Just(1e300)],
        velocity in any::<f64>(),
        contact in (0u32..14, 0u32..14, any::<f64>()),
    ) {
        let mut data: SnapshotData = serde_json::from_slice(&valid_snapshot()).unwrap();
        data.cell_lengths = cell;
        data.radius[2] = radius;
        data.position[5][1] = position;
        data.velocity[3][0] = velocity;
        data.contacts.push(contact_tuple(contact));
        check_snapshot(&serde_json::to_vec(&data).unwrap());
    }
}

fn contact_tuple((i, j, f): (u32, u32, f64)) -> (u32, u32, f64, f64) {
    (i, j, f, 0.0)
}
