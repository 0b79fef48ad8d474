//! What the command line changes in a scenario, applied in one order by every
//! command (`sim`, `run`, `soak`) and every runtime process, so that they all run
//! the same scenario: the file (or the paper's), then `--tm`/`--ts`, then
//! `--profile`, then `--controller`, then the soak's rate and duration.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{FieldError, LoadError, Scenario, check_delay};

/// Command-line overrides of a scenario. Serialisable: the launcher hands the
/// very value it applied to each process it starts.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Overrides {
    /// `--tm`: `T_m` (s), replacing the scenario's master → slave network.
    pub tm_s: Option<f64>,
    /// `--ts`: `T_s` (s), replacing the scenario's slave → master network.
    pub ts_s: Option<f64>,
    /// `--profile`: a delay profile (library name or file) on both directions.
    pub profile: Option<String>,
    /// `--controller`: one controller kind on both sides.
    pub controller: Option<String>,
    /// `--rate`: the tick rate (Hz).
    pub rate_hz: Option<f64>,
    /// `teleop soak`: run this long (s), the human's push repeating.
    pub soak_s: Option<f64>,
    /// `--link-timeout-ms`: `[safety] link_timeout_ms`.
    pub link_timeout_ms: Option<f64>,
    /// `--on-fault`: `[safety] on_fault`.
    pub on_fault: Option<super::OnFault>,
}

impl Overrides {
    /// The scenario at `path` (the paper's when `None`) with these overrides.
    pub fn load(&self, path: Option<&Path>) -> Result<Scenario, LoadError> {
        let sc = match path {
            Some(p) => Scenario::from_file(p)?,
            None => Scenario::paper(),
        };
        self.apply(sc)
    }

    /// `sc` with these overrides, in the order the module doc gives.
    pub fn apply(&self, mut sc: Scenario) -> Result<Scenario, LoadError> {
        // Two flags that set the same direction's network contradict each other.
        if self.profile.is_some() {
            for (flag, set) in [("--tm", self.tm_s.is_some()), ("--ts", self.ts_s.is_some())] {
                if set {
                    return Err(FieldError {
                        path: flag.into(),
                        value: format!("{} s", if flag == "--tm" { self.tm_s } else { self.ts_s }.unwrap_or(0.0)),
                        allowed: format!(
                            "{flag} or --profile, not both: --profile {:?} already sets that direction's delay",
                            self.profile.as_deref().unwrap_or("")
                        ),
                    }
                    .into());
                }
            }
        }
        if let Some(tm) = self.tm_s {
            sc.network.tm_s = check_delay("--tm", tm)?;
            sc.network.m2s = None;
        }
        if let Some(ts) = self.ts_s {
            sc.network.ts_s = check_delay("--ts", ts)?;
            sc.network.s2m = None;
        }
        if let Some(p) = &self.profile {
            sc = sc.with_profile(p)?;
        }
        if let Some(k) = &self.controller {
            let kind = k.parse().map_err(|allowed| FieldError {
                path: "--controller".into(),
                value: format!("{k:?}"),
                allowed,
            })?;
            sc = sc.with_controller(kind);
        }
        if let Some(r) = self.rate_hz {
            if !(r.is_finite() && (super::limits::MIN_RATE_HZ..=super::limits::MAX_RATE_HZ).contains(&r)) {
                return Err(FieldError {
                    path: "--rate".into(),
                    value: super::short_number(r),
                    allowed: format!(
                        "a rate from {} to {} Hz",
                        super::limits::MIN_RATE_HZ,
                        super::limits::MAX_RATE_HZ
                    ),
                }
                .into());
            }
            sc.timing.rate_hz = r;
        }
        if let Some(d) = self.soak_s {
            if !(d.is_finite() && d > 0.0 && d <= super::limits::MAX_DURATION_S) {
                return Err(FieldError {
                    path: "--duration".into(),
                    value: format!("{d} s"),
                    allowed: format!("a duration > 0 and up to {} s (24 h)", super::limits::MAX_DURATION_S),
                }
                .into());
            }
            sc = sc.for_soak(d);
        }
        if let Some(ms) = self.link_timeout_ms {
            sc.safety.link_timeout_ms = ms;
        }
        if let Some(p) = self.on_fault {
            sc.safety.on_fault = p;
        }
        let path =
            if self.link_timeout_ms.is_some() { "--link-timeout-ms" } else { "safety.link_timeout_ms" };
        super::check_link_timeout(path, sc.safety.link_timeout_ms, sc.timing.rate_hz)?;
        Ok(sc)
    }
}
