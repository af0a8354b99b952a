//! `include/selfsense.h` against the Rust definitions: every enumerator's value, every
//! struct's fields (names, order, offsets, size) and the declared functions.
use selfsense_core::pipeline::WindowRecord;
use selfsense_ffi::*;
use std::collections::BTreeMap;
use std::mem::{offset_of, size_of};

fn header() -> String {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/include/selfsense.h");
    std::fs::read_to_string(path).unwrap()
}

/// The header without its comments.
fn code() -> String {
    let h = header();
    let mut out = String::new();
    let mut rest = h.as_str();
    while let Some(i) = rest.find("/*") {
        out.push_str(&rest[..i]);
        let j = rest[i..].find("*/").expect("unterminated comment");
        rest = &rest[i + j + 2..];
    }
    out.push_str(rest);
    out
}

/// `NAME = value` of every enumerator and `#define NAME value` of the header.
fn constants() -> BTreeMap<String, i64> {
    let mut m = BTreeMap::new();
    for line in code().lines() {
        let t = line.trim().trim_end_matches(',');
        if let Some(d) = t.strip_prefix("#define ") {
            let mut it = d.split_whitespace();
            if let (Some(n), Some(v)) = (it.next(), it.next()) {
                if let Ok(v) = v.parse() {
                    m.insert(n.to_owned(), v);
                }
            }
        } else if let Some((n, v)) = t.split_once(" = ") {
            if n.starts_with("SS_") {
                m.insert(n.to_owned(), v.trim().parse().unwrap());
            }
        }
    }
    m
}

/// The fields of `typedef struct NAME { ... } NAME;`: (name, type) in order.
fn fields(name: &str) -> Vec<(String, String)> {
    let c = code();
    let start = c
        .find(&format!("typedef struct {name} {{"))
        .unwrap_or_else(|| panic!("no struct {name}"));
    let body = &c[start..];
    let body = &body[body.find('{').unwrap() + 1..body.find('}').unwrap()];
    body.split(';')
        .map(str::trim)
        .filter(|d| !d.is_empty())
        .map(|d| {
            let (ty, n) = d.rsplit_once(' ').unwrap();
            (n.to_owned(), ty.trim().to_owned())
        })
        .collect()
}

/// Offsets and size of a header struct by the C rules (natural alignment of each field).
fn layout(name: &str) -> (Vec<(String, usize)>, usize) {
    let mut off = 0usize;
    let mut align = 1usize;
    let mut out = Vec::new();
    for (n, ty) in fields(name) {
        let (size, a) = match ty.as_str() {
            "double" => (8, 8),
            "uint32_t" | "int32_t" => (4, 4),
            nested => {
                let (_, s) = layout(nested);
                (s, 8)
            }
        };
        off = off.next_multiple_of(a);
        out.push((n, off));
        off += size;
        align = align.max(a);
    }
    (out, off.next_multiple_of(align))
}

macro_rules! named {
    ($($n:ident),* $(,)?) => { vec![$((stringify!($n).to_owned(), $n as i64)),*] };
}

macro_rules! offsets {
    ($t:ty; $($f:ident),* $(,)?) => { vec![$((stringify!($f).to_owned(), offset_of!($t, $f))),*] };
}

#[test]
fn every_constant_has_the_rust_value() {
    let rust: BTreeMap<String, i64> = named![
        SS_ABI_VERSION,
        SS_OK,
        SS_ERR_NULL,
        SS_ERR_CONFIG,
        SS_ERR_CAPACITY,
        SS_ERR_INPUT,
        SS_ERR_ALLOC,
        SS_ERR_UNSUPPORTED,
        SS_ERR_INTERNAL,
        SS_ALGORITHM_IQ,
        SS_ALGORITHM_GOERTZEL,
        SS_ALGORITHM_IQ_F32,
        SS_ALGORITHM_IQ_Q15,
        SS_WINDOW_RECT,
        SS_WINDOW_HANN,
        SS_WINDOW_HAMMING,
        SS_WINDOW_BLACKMAN,
        SS_WINDOW_BLACKMAN_HARRIS,
        SS_WINDOW_FLATTOP,
        SS_WINDOW_KAISER,
        SS_METHOD_PHASOR_RS,
        SS_METHOD_PHASOR_RP,
        SS_METHOD_A1_EXACT,
        SS_METHOD_A1,
        SS_METHOD_A1_PRINTED,
    ]
    .into_iter()
    .collect();
    assert_eq!(constants(), rust);
}

#[test]
fn the_record_mirrors_window_record() {
    let (fields, size) = layout("ss_record");
    let names: Vec<&str> = fields.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, WindowRecord::FIELDS);
    for (i, (_, off)) in fields.iter().enumerate() {
        assert_eq!(*off, 8 * i);
    }
    assert_eq!(size, size_of::<WindowRecord>());
    assert_eq!(size, 13 * 8);
    // the two phasors are where the flat field names say
    assert_eq!(offset_of!(WindowRecord, vm), 16);
    assert_eq!(offset_of!(WindowRecord, faults), 12 * 8);
}

#[test]
fn the_config_structs_match() {
    type Layout = (Vec<(String, usize)>, usize);
    let cases: Vec<(&str, Layout)> = vec![
        (
            "ss_config",
            (
                offsets![SsConfig; fs, f, window_length, hop, algorithm, window, window_beta,
                circuit, supply, method, has_pid, filter_cutoff, kp, ki, kd, out_min, out_max,
                setpoint],
                size_of::<SsConfig>(),
            ),
        ),
        (
            "ss_circuit",
            (offsets![SsCircuit; rm, ct, rs, rp], size_of::<SsCircuit>()),
        ),
        (
            "ss_supply",
            (
                offsets![SsSupply; rps, rpp, cf, r_source],
                size_of::<SsSupply>(),
            ),
        ),
    ];
    for (name, rust) in cases {
        assert_eq!(layout(name), rust, "{name}");
    }
    // the header's own compile-time check states the same size
    assert!(code().contains(&format!("sizeof(ss_config) == {}", size_of::<SsConfig>())));
}

#[test]
fn every_function_is_declared() {
    let c = code();
    // the identifier in front of every '('
    let mut declared: Vec<String> = c
        .match_indices('(')
        .map(|(i, _)| {
            let head = &c[..i];
            let start = head
                .rfind(|ch: char| !(ch.is_alphanumeric() || ch == '_'))
                .map_or(0, |j| j + 1);
            head[start..].to_owned()
        })
        .filter(|w| w.starts_with("ss_"))
        .collect();
    declared.sort();
    // each is a symbol of the library (a fn item of that name coerces to a pointer)
    let exported: Vec<(&str, usize)> = vec![
        ("ss_abi_version", ss_abi_version as *const () as usize),
        ("ss_config_default", ss_config_default as *const () as usize),
        ("ss_pipeline_free", ss_pipeline_free as *const () as usize),
        ("ss_pipeline_last", ss_pipeline_last as *const () as usize),
        (
            "ss_pipeline_last_error",
            ss_pipeline_last_error as *const () as usize,
        ),
        ("ss_pipeline_new", ss_pipeline_new as *const () as usize),
        (
            "ss_pipeline_outputs_for",
            ss_pipeline_outputs_for as *const () as usize,
        ),
        (
            "ss_pipeline_process_i16",
            ss_pipeline_process_i16 as *const () as usize,
        ),
        ("ss_pipeline_reset", ss_pipeline_reset as *const () as usize),
        (
            "ss_pipeline_set_setpoint",
            ss_pipeline_set_setpoint as *const () as usize,
        ),
        ("ss_status_message", ss_status_message as *const () as usize),
    ];
    let names: Vec<String> = exported.iter().map(|(n, _)| n.to_string()).collect();
    assert_eq!(declared, names);
    assert!(exported.iter().all(|(_, p)| *p != 0));
}
