//! `teleop iox2-config --instance NAME`: the iceoryx2 config file that makes
//! the `iox2` CLI see an instance's services. The CLI reads
//! `./config/iceoryx2.toml`, then `~/.config/iceoryx2/iceoryx2.toml`, then
//! `/etc/iceoryx2/iceoryx2.toml`; Teleop's services live under the prefix
//! `teleop_<instance>_` (docs/WIRE.md), which the default config (`iox2_`)
//! does not show.

use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result, anyhow, bail};
use teleop_runtime::wire::{check_instance, instance_prefix};

/// The config text for `instance`.
pub fn config_text(instance: &str) -> String {
    format!(
        "# iceoryx2 config for Teleop instance {instance:?} (teleop iox2-config).\n\
         # With it, `iox2 service list` and `iox2 service details teleop/{instance}/<service>`\n\
         # show that instance's services (docs/WIRE.md lists them).\n\
         [global]\n\
         prefix = \"{}\"\n",
        instance_prefix(instance)
    )
}

/// Writes (or prints) the config.
pub fn run(args: &crate::cli::Iox2ConfigArgs) -> Result<ExitCode> {
    check_instance(&args.instance).map_err(|e| anyhow!(e))?;
    let text = config_text(&args.instance);
    if args.out == Path::new("-") {
        crate::console::print(&text);
        return Ok(ExitCode::SUCCESS);
    }
    if args.out.exists() && !args.force {
        bail!("{} exists; pass --force to replace it, or --out another path (- prints)", args.out.display());
    }
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    std::fs::write(&args.out, &text).with_context(|| format!("writing {}", args.out.display()))?;
    crate::console::out(&format!(
        "wrote {}: from this directory, `iox2 service list` shows instance {:?}",
        args.out.display(),
        args.instance
    ));
    Ok(ExitCode::SUCCESS)
}
