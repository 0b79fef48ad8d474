//! `bridge.json`: the bridge's report, written atomically through the record
//! (`teleop_record::dir::write_atomic`) at each stage of the run.

use super::*;

/// Writes a bridge's report to `dir/bridge.json` atomically.
/// The peers refused so far are taken into it first.
pub(crate) fn write_report(report: &mut BridgeReport, dir: &Path) -> Result<(), BridgeError> {
    report.refused = Some(crate::refusals::counts());
    let path = dir.join(REPORT_FILE);
    let text = serde_json::to_string_pretty(report).unwrap_or_default() + "\n";
    teleop_record::dir::write_atomic(&path, text)
        .map_err(|source| BridgeError::Io { what: format!("writing {}", path.display()), source })
}
