//! docs/WIRE.md against the Rust types and service settings (issue 13): every
//! payload's type name, size, alignment and fields (name, type, offset, in
//! order, all of them), every service's pattern, payload and settings, and the
//! layout version. The Python package checks its ctypes structures against the
//! same document (python/tests/test_tap.py), so the three cannot drift.

use std::collections::BTreeMap;
use std::mem::{align_of, offset_of, size_of};

use teleop_runtime::ipc::{
    EVENT_MAX_LISTENERS, EVENT_MAX_NOTIFIERS, MAX_TAPS, PROFILE_MAX_CLIENTS, PROFILE_MAX_SERVERS, spec,
};
use teleop_runtime::wire::services::{ALL, Pattern};
use teleop_runtime::wire::{
    Control, Grant, PlantState, PlantTorque, ProfileRequest, ProfileResponse, ProfileState, Status,
    WIRE_LAYOUT_KEY, WIRE_LAYOUT_VERSION, WireSample,
};

/// One field as the document states it or as the compiler lays it out.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Field {
    name: String,
    ty: String,
    offset: usize,
}

/// A payload: type name, size, alignment, fields in order.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Layout {
    size: usize,
    align: usize,
    fields: Vec<Field>,
}

fn type_of<T, F>(_: fn(&T) -> &F) -> String {
    std::any::type_name::<F>().to_string()
}

/// The compiler's layout of `$t`, listing every field (the destructuring
/// fails to compile if a field is added and not listed here).
macro_rules! layout {
    ($t:ident { $($f:ident),* $(,)? }) => {{
        #[allow(dead_code)]
        fn exhaustive(x: $t) {
            let $t { $($f: _),* } = x;
        }
        let name = teleop_runtime::wire::type_name::<$t>().to_string();
        (name, Layout {
            size: size_of::<$t>(),
            align: align_of::<$t>(),
            fields: vec![$(Field {
                name: stringify!($f).to_string(),
                ty: type_of(|x: &$t| &x.$f),
                offset: offset_of!($t, $f),
            }),*],
        })
    }};
}

fn rust_layouts() -> BTreeMap<String, Layout> {
    [
        layout!(WireSample {
            seq,
            tick_mono_ns,
            publish_ns,
            release_ns,
            due_ns,
            state,
            flags,
            q,
            qd,
            qdd,
            tau
        }),
        layout!(Grant { tick }),
        layout!(Control { command, reserved, epoch_ns }),
        layout!(Status { process, state, pid }),
        layout!(ProfileState { m2s_from_seq, s2m_from_seq, m2s_len, s2m_len, m2s_name, s2m_name }),
        layout!(ProfileRequest { directions, len, path }),
        layout!(ProfileResponse { accepted, len, message }),
        layout!(PlantTorque { seq, tick_mono_ns, period_ns, tau }),
        layout!(PlantState { seq, publish_ns, q, qd, qdd, f_ext }),
    ]
    .into_iter()
    .collect()
}

fn doc() -> String {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/WIRE.md");
    std::fs::read_to_string(path).expect("docs/WIRE.md")
}

/// The cells of a table row, backticks stripped.
fn cells(line: &str) -> Vec<String> {
    line.trim().trim_matches('|').split('|').map(|c| c.trim().trim_matches('`').to_string()).collect()
}

/// The payload sections: `### \`name\` — size S, align A` and their field tables.
fn doc_layouts(doc: &str) -> BTreeMap<String, Layout> {
    let mut out = BTreeMap::new();
    let mut current: Option<(String, Layout)> = None;
    for line in doc.lines() {
        if let Some(head) = line.strip_prefix("### `") {
            if let Some((name, l)) = current.take() {
                out.insert(name, l);
            }
            let (name, rest) = head.split_once('`').expect("payload heading");
            let nums: Vec<usize> =
                rest.split(|c: char| !c.is_ascii_digit()).filter_map(|w| w.parse().ok()).collect();
            assert_eq!(nums.len(), 2, "heading {line:?}: want `— size S, align A`");
            current = Some((name.to_string(), Layout { size: nums[0], align: nums[1], fields: vec![] }));
        } else if line.starts_with("## ") {
            if let Some((name, l)) = current.take() {
                out.insert(name, l);
            }
        } else if let Some((_, l)) = current.as_mut()
            && line.starts_with("| `")
        {
            let c = cells(line);
            l.fields.push(Field {
                name: c[0].clone(),
                ty: c[1].clone(),
                offset: c[2].parse().unwrap_or_else(|_| panic!("offset of {line:?}")),
            });
        }
    }
    if let Some((name, l)) = current.take() {
        out.insert(name, l);
    }
    out
}

#[test]
fn every_payload_is_documented_exactly() {
    let (rust, doc) = (rust_layouts(), doc_layouts(&doc()));
    assert_eq!(
        rust.keys().collect::<Vec<_>>(),
        doc.keys().collect::<Vec<_>>(),
        "docs/WIRE.md documents other payloads than runtime/src/wire.rs defines"
    );
    for (name, want) in &rust {
        assert_eq!(&doc[name], want, "docs/WIRE.md section {name} differs from the Rust layout");
        // The document promises no hidden padding beyond the fields and the tail.
        let end = want.fields.iter().map(|f| f.offset).max().unwrap_or(0);
        assert!(end < want.size, "{name}");
    }
}

#[test]
fn every_service_and_its_settings_are_documented() {
    let doc = doc();
    let section = doc.split("## Services").nth(1).expect("a Services section");
    let section = section.split("\n## ").next().expect("its end");
    let rows: BTreeMap<String, Vec<String>> =
        section.lines().filter(|l| l.starts_with("| `")).map(cells).map(|c| (c[0].clone(), c)).collect();
    for (leaf, pattern) in ALL {
        let row = rows.get(leaf).unwrap_or_else(|| panic!("docs/WIRE.md has no row for service {leaf}"));
        match pattern {
            Pattern::PublishSubscribe(payload) => {
                let s = spec(leaf);
                let want = [
                    payload.to_string(),
                    s.max_publishers.to_string(),
                    s.max_subscribers.to_string(),
                    s.buffer.to_string(),
                    s.history.to_string(),
                ];
                assert_eq!(
                    row[1..6],
                    want,
                    "docs/WIRE.md row of {leaf}: payload, publishers, subs, buffer, history"
                );
            }
            Pattern::Event => assert_eq!(row.len(), 3, "{leaf} is documented as an event service"),
            Pattern::RequestResponse(req, resp) => assert_eq!(row[1..3], [req.to_string(), resp.to_string()]),
        }
    }
    assert_eq!(rows.len(), ALL.len(), "docs/WIRE.md lists services that do not exist");
    assert!(
        doc.contains(&format!(
            "`max_notifiers` {EVENT_MAX_NOTIFIERS}, `max_listeners` {EVENT_MAX_LISTENERS}"
        ))
    );
    assert!(
        doc.contains(&format!("`max_servers` {PROFILE_MAX_SERVERS}, `max_clients` {PROFILE_MAX_CLIENTS}"))
    );
    assert!(doc.contains(&format!("plus {MAX_TAPS} taps")), "the tap count");
    // Every data service admits the taps the document promises.
    const { assert!(MAX_TAPS >= 8) };
}

#[test]
fn the_layout_version_is_documented() {
    let doc = doc();
    assert!(doc.contains(&format!("**Wire layout version: {WIRE_LAYOUT_VERSION}.**")), "the version line");
    assert!(doc.contains(&format!("`{WIRE_LAYOUT_KEY} = \"{WIRE_LAYOUT_VERSION}\"`")), "the attribute");
    assert!(doc.contains(&format!("| {WIRE_LAYOUT_VERSION} | ")), "the version's history row");
}

/// A service of another wire layout (an older Teleop, or a tap that created
/// it) is refused at once by Teleop's processes and by a tap, naming both
/// layouts; the same service with this layout opens.
#[test]
fn another_wire_layout_is_refused_with_both_versions_named() {
    use iceoryx2::prelude::*;
    use iceoryx2::service::attribute::{AttributeKey, AttributeSpecifier, AttributeValue};
    let instance = format!("t{}-layout", std::process::id());
    let cfg = teleop_runtime::ipc::instance_config(&instance).expect("config");
    let node = NodeBuilder::new().config(&cfg).create::<ipc::Service>().expect("foreign node");
    let name: ServiceName =
        teleop_runtime::wire::services::name(&instance, "control").as_str().try_into().unwrap();
    let old = AttributeSpecifier::new()
        .define(&AttributeKey::try_from(WIRE_LAYOUT_KEY).unwrap(), &AttributeValue::try_from("0").unwrap())
        .unwrap();
    let _service = node
        .service_builder(&name)
        .publish_subscribe::<Control>()
        .history_size(1)
        .subscriber_max_buffer_size(8)
        .max_publishers(1)
        .max_subscribers(4 + MAX_TAPS)
        .create_with_attributes(&old)
        .expect("an old-layout service");
    let ipc = teleop_runtime::ipc::Ipc::new(&instance, "launch").expect("node");
    let t0 = std::time::Instant::now();
    let e = ipc.publisher::<Control>("control").expect_err("another layout");
    let msg = teleop_runtime::chain(&e);
    assert!(
        msg.contains("wire layout 0") && msg.contains(&format!("speaks layout {WIRE_LAYOUT_VERSION}")),
        "{msg}"
    );
    assert!(t0.elapsed() < std::time::Duration::from_millis(500), "refused at once, not after retries");
    let mut tap = teleop_runtime::tap::Tap::new(&instance, "tap.layout").expect("tap");
    let msg = teleop_runtime::chain(&tap.attach().expect_err("a tap refuses it too"));
    assert!(msg.contains("wire layout 0"), "{msg}");
    // This layout's status service opens (created by Teleop: the attribute is defined).
    let _status = ipc.subscriber::<Status>("status").expect("status");
    let found = teleop_runtime::ipc::service_layout(
        &cfg,
        &teleop_runtime::wire::services::name(&instance, "status").as_str().try_into().unwrap(),
        MessagingPattern::PublishSubscribe,
    )
    .expect("details");
    assert_eq!(found, Some(WIRE_LAYOUT_VERSION.to_string()));
}
