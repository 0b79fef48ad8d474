//! The command line (clap derive), one struct per subcommand.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};
use teleop_common::control::Role;
use teleop_common::scenario::{OnFault, Overrides};
use teleop_common::vocab::ClockMode;
pub use teleop_runtime::args::RtArgs;

/// What every command's exit code means (printed under `--help`).
pub const EXIT_CODES: &str = "Exit codes: 0 completed (a warning line after link losses that all resumed); \
1 faulted; 2 refused input or an error before anything ran; 3 diverged; 4 ran to the end with a side still \
in its safe state (a link loss that never resumed); 130 interrupted (Ctrl-C, SIGTERM, SIGHUP). A closed or \
full stdout never changes the exit code.";

/// `teleop soak`'s exit codes: [`EXIT_CODES`] and its verdict.
pub const SOAK_EXIT_CODES: &str = "Exit codes: 0 completed and the verdict passed; 1 faulted, or the verdict \
failed (held ticks per million over --max-missed-per-million, or a sample lost; the reason is printed); 2 refused \
input or an error before anything ran; 3 diverged; 4 ran to the end with a side still in its safe state (a link \
loss that never resumed); 130 interrupted (Ctrl-C, SIGTERM, SIGHUP). A closed or full stdout never changes the \
exit code.";

/// Teleop: bilateral teleoperation with the adaptive fuzzy NFTSM controller over
/// delayed links.
#[derive(Debug, Parser)]
#[command(
    name = "teleop",
    version,
    about = "Teleop: bilateral teleoperation under delay (the adaptive fuzzy NFTSM of Yang, Hua and Guan): \
             simulate, run the three processes, soak, sweep, report, export, watch",
    after_help = EXIT_CODES,
    propagate_version = true
)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run both sides in one process in virtual time (the reference run).
    #[command(after_help = EXIT_CODES)]
    Sim(SimArgs),
    /// Run master, slave and channel as three processes over shared memory.
    #[command(after_help = EXIT_CODES)]
    Run(RunArgs),
    /// Run the three processes for a long time and report loop timing.
    #[command(after_help = SOAK_EXIT_CODES)]
    Soak(SoakArgs),
    /// Rebuild a directory's outputs: a run's or a soak's from its logs (after a
    /// crash, or with a newer teleop); a simulation's by running it again and
    /// comparing; a sweep's from its points.
    #[command(after_help = EXIT_CODES)]
    Report(ReportArgs),
    /// The paper's comparisons in one command: all six controllers on its
    /// scenario, its figures 2-22 under their numbers, and report.html.
    Paper(PaperArgs),
    /// Many simulations over a grid of scenario and profile parameters, on
    /// every core: sweep.csv, heat maps, stability regions, a ranking; `merge`
    /// joins shards.
    Sweep(SweepArgs),
    /// Delay profiles: list, show, set (a live swap), convert a ping log.
    #[command(subcommand)]
    Profile(ProfileCmd),
    /// Convert a run's or a simulation's directory: `--mcap FILE` for
    /// Foxglove, PlotJuggler and Rerun.
    Export(ExportArgs),
    /// Watch a run live in the terminal (attaches as a tap; waits for a run
    /// of the instance to start).
    Watch(WatchArgs),
    /// Write the iceoryx2 config that makes the `iox2` CLI see an instance's
    /// services (`iox2 service list`, `iox2 service details`).
    #[command(name = "iox2-config")]
    Iox2Config(Iox2ConfigArgs),
    /// Merge the two hosts' directories of a run across two hosts into the
    /// results of one run (when the master host could not fetch the slave
    /// host's logs at the end).
    Merge(MergeArgs),
    /// An outside plant for one side of a run (`[<side>.plant] kind =
    /// "external"`): `--model two-link` is the built-in arm as its own
    /// process, serving the side's plant services until the run ends.
    Plant(PlantArgs),
    /// Serve a live run to Foxglove (its WebSocket protocol): both arms in
    /// 3-D with the delayed remote poses, joint states, errors, torques, the
    /// achieved delay per direction, the safety state and the events; a tap,
    /// never in a loop, that follows the instance from run to run.
    Foxglove(FoxgloveArgs),
    /// A link's keys for mutual TLS across two hosts: `init` makes the link's
    /// CA and each role's certificate and key, `show` says what is there and
    /// when it expires.
    #[command(subcommand)]
    Keys(KeysCmd),
    /// One runtime process (started by `teleop run`, not by hand).
    #[command(hide = true)]
    Process(ProcessCmd),
}

/// `teleop keys`.
#[derive(Debug, Subcommand)]
pub enum KeysCmd {
    /// Make a link's CA and one certificate and private key per role in DIR
    /// (ca.pem, master.pem, master.key, slave.pem, slave.key; keys 0600; the
    /// CA's own key is not kept). Copy ca.pem and a role's two files to
    /// that role's host.
    Init(KeysInitArgs),
    /// What DIR holds: each certificate's name, issuer, validity and
    /// fingerprint, and the private keys with their modes.
    Show(KeysShowArgs),
}

/// `teleop keys init`.
#[derive(Debug, Args)]
pub struct KeysInitArgs {
    /// The directory to make the keys in (made if missing).
    pub dir: PathBuf,
    /// The link the keys are for (the --link both hosts run with).
    #[arg(long)]
    pub link: String,
    /// Days the certificates are valid for.
    #[arg(long, default_value_t = teleop_bridge::keys::DEFAULT_DAYS)]
    pub days: u32,
    /// Replace keys already in DIR.
    #[arg(long)]
    pub force: bool,
}

/// `teleop keys show`.
#[derive(Debug, Args)]
pub struct KeysShowArgs {
    /// A directory made by `teleop keys init`.
    pub dir: PathBuf,
}

/// `teleop foxglove`.
#[derive(Debug, Args)]
pub struct FoxgloveArgs {
    /// The scenario whose arms to draw (their link lengths); the paper's when
    /// left out.
    pub scenario: Option<PathBuf>,
    /// The run's instance.
    #[arg(long, default_value = "default")]
    pub instance: String,
    /// The address to serve on (loopback by default; `0.0.0.0` for every
    /// interface).
    #[arg(long, default_value = "127.0.0.1")]
    pub host: String,
    /// The port (0: any free one, printed).
    #[arg(long, default_value_t = 8765)]
    pub port: u16,
    /// At most this many messages a second per topic and stream (left out:
    /// every sample, 1 kHz for the paper's run).
    #[arg(long)]
    pub rate_hz: Option<f64>,
    /// Messages queued per client; a client that reads slower loses its own
    /// oldest messages, never the run's.
    #[arg(long, default_value_t = 4096)]
    pub backlog: usize,
}

/// `teleop plant`.
#[derive(Debug, Args)]
pub struct PlantArgs {
    /// The run's scenario (its arm, initial state, outside load and length);
    /// the paper's when left out.
    pub scenario: Option<PathBuf>,
    /// Whose plant: master or slave.
    #[arg(long, value_parser = parse_role)]
    pub role: Role,
    /// The plant: two-link (the scenario's arm under the role's outside load,
    /// integrated exactly as the built-in plant).
    #[arg(long, default_value = "two-link")]
    pub model: PlantModel,
    /// The run's instance.
    #[arg(long, default_value = "default")]
    pub instance: String,
    /// Seconds without a torque, once the run has begun, after which the
    /// plant gives up (the side is gone).
    #[arg(long, default_value_t = 10.0)]
    pub idle_s: f64,
    /// SCHED_FIFO at this priority (1-99) for the plant's thread, as a real
    /// arm's driver runs (falls back with a warning where not allowed).
    #[arg(long)]
    pub rt_priority: Option<i32>,
    /// Real time: poll for each torque from this long before its tick (µs,
    /// 0 to 10000) instead of sleeping on the wake event, so that the
    /// plant's own wake-up leaves the round trip (0: sleep).
    #[arg(long, default_value_t = 0)]
    pub spin_us: u64,
    /// Drill: at this run time (s) stop answering for `--stall-s`, as a
    /// driver that hangs (real time: the side sees `plant_late`, then
    /// `plant_lost`, and resumes when the states are on time again).
    #[arg(long)]
    pub stall_at_s: Option<f64>,
    /// Drill: how long the stall of `--stall-at-s` lasts (s).
    #[arg(long, default_value_t = 1.0)]
    pub stall_s: f64,
    /// Drill: answer the torque of this run time (s) with a non-finite state
    /// (`q` NaN): the side faults and records nothing non-finite.
    #[arg(long)]
    pub nan_at_s: Option<f64>,
}

/// What `teleop plant` runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PlantModel {
    /// The shipped two-link arm (MODEL §1), the built-in plant's model.
    TwoLink,
}

/// `teleop run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The scenario and its network.
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Controller on both sides (nftsm, ntsm, ftsm, pd, pdd, dff); the scenario's
    /// when left out.
    #[arg(long)]
    pub controller: Option<String>,
    /// Instance name: service names and shared-memory files carry it, so runs
    /// with different names never see each other.
    #[arg(long, default_value = "default")]
    pub instance: String,
    /// Output directory; a fresh one under runs/ when left out. A directory
    /// that is not empty is refused unless --force.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write into a non-empty --out directory (files of the same name are
    /// replaced; others stay).
    #[arg(long)]
    pub force: bool,
    /// realtime: wall-clock ticks; virtual: lockstep, as fast as possible,
    /// bit-identical to `teleop sim`.
    #[arg(long, default_value = "realtime")]
    pub clock: ClockMode,
    /// Real-time setup of the three processes.
    #[command(flatten)]
    pub rt: RtArgs,
    /// When a process dies or ends early: hold (keep the survivors in their
    /// safe states and restart it, at most `[safety] max_restarts` times) or
    /// stop (stop all, exit 1). Overrides `[safety] on_fault`.
    #[arg(long)]
    pub on_fault: Option<OnFault>,
    /// No figures and no report.html (the CSVs, logs and summary.json only).
    #[arg(long)]
    pub no_plots: bool,
    /// Also write the run as MCAP (`recording.mcap` in the output directory).
    #[arg(long)]
    pub mcap: bool,
    /// No live status line on the terminal while the run goes.
    #[arg(long)]
    pub quiet: bool,
    /// Across two hosts: this host's part.
    #[command(flatten)]
    pub split: SplitArgs,
}

/// `teleop run` on one host of a run across two hosts (README "Across
/// hosts"): each host runs its side, a channel for the direction it receives
/// and a bridge to the other host over Zenoh.
#[derive(Debug, Clone, Default, Args)]
pub struct SplitArgs {
    /// The side this host runs (master or slave); without it all three
    /// processes run on this host.
    #[arg(long, value_parser = parse_role)]
    pub role: Option<Role>,
    /// A Zenoh endpoint to listen on (e.g. tcp/0.0.0.0:7447); repeatable.
    #[arg(long, value_name = "ENDPOINT", requires = "role")]
    pub listen: Vec<String>,
    /// A Zenoh endpoint of the other host to connect to (e.g.
    /// tcp/192.168.1.20:7447); repeatable.
    #[arg(long, value_name = "ENDPOINT", requires = "role")]
    pub connect: Vec<String>,
    /// The name both hosts share (Zenoh keys teleop/<link>/…); the
    /// instance name when left out.
    #[arg(long, requires = "role")]
    pub link: Option<String>,
    /// The link's keys (`teleop keys init DIR --link LINK`): the bridges run
    /// mutual TLS 1.3 with this host's role's certificate; the endpoints are
    /// tls/HOST:PORT (over TCP) or quic/HOST:PORT (over QUIC).
    #[arg(long, value_name = "DIR", requires = "role")]
    pub keys: Option<PathBuf>,
    /// Plain TCP (tcp/HOST:PORT endpoints), no authentication, no
    /// encryption: any host that reaches the port can drive the arm. Said in
    /// the run table, summary.json and launch.log.
    #[arg(long, requires = "role", conflicts_with = "keys")]
    pub insecure: bool,
    /// A Zenoh configuration file (JSON5: routers, scouting); --listen,
    /// --connect and the TLS and access control of --keys are applied on top
    /// of it.
    #[arg(long, value_name = "FILE", requires = "role")]
    pub zenoh_config: Option<PathBuf>,
    /// estimate: measure the offset of the two hosts' clocks NTP-style over
    /// Zenoh; trust: the hosts' realtime clocks are synchronised (PTP, chrony).
    #[arg(long, default_value = "estimate", requires = "role")]
    pub clocks: teleop_runtime::args::ClockSync,
    /// How long to wait for the other host (s).
    #[arg(long, default_value_t = 120.0, requires = "role")]
    pub wait_s: f64,
}

fn parse_role(text: &str) -> Result<Role, String> {
    match text {
        "master" => Ok(Role::Master),
        "slave" => Ok(Role::Slave),
        other => Err(format!("{other:?}: allowed: master or slave")),
    }
}

/// `teleop merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The master host's run directory (the merged results are written here).
    pub master_dir: PathBuf,
    /// The slave host's run directory (its logs are copied into MASTER_DIR/remote).
    pub slave_dir: PathBuf,
}

/// `teleop export`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// A `teleop run` or `teleop sim` output directory.
    pub dir: PathBuf,
    /// Write the recording as MCAP to this file (a new one: an existing file
    /// only with --force, and never one of the run's own files).
    #[arg(long, value_name = "FILE")]
    pub mcap: PathBuf,
    /// Replace FILE if it exists.
    #[arg(long)]
    pub force: bool,
}

/// `teleop watch`.
#[derive(Debug, Args)]
pub struct WatchArgs {
    /// The run's instance.
    #[arg(long, default_value = "default")]
    pub instance: String,
    /// Seconds of history the sparklines show.
    #[arg(long, default_value_t = 5.0)]
    pub window_s: f64,
    /// Headless: no terminal UI; print a text frame every --every seconds to
    /// stdout (for logs and tests) and end when the run ends.
    #[arg(long)]
    pub headless: bool,
    /// Headless: seconds between frames.
    #[arg(long, default_value_t = 1.0)]
    pub every: f64,
    /// Give up if no run starts within this many seconds (0: wait forever).
    #[arg(long, default_value_t = 0.0)]
    pub timeout_s: f64,
}

/// `teleop iox2-config`.
#[derive(Debug, Args)]
pub struct Iox2ConfigArgs {
    /// The instance.
    #[arg(long, default_value = "default")]
    pub instance: String,
    /// Where to write it (the iox2 CLI reads `config/iceoryx2.toml` in the
    /// current directory first); `-` prints it.
    #[arg(long, default_value = "config/iceoryx2.toml")]
    pub out: PathBuf,
    /// Replace an existing file.
    #[arg(long)]
    pub force: bool,
}

impl RunArgs {
    /// What the command line changes in the scenario.
    pub fn overrides(&self) -> Overrides {
        Overrides {
            controller: self.controller.clone(),
            on_fault: self.on_fault,
            ..self.scenario.overrides()
        }
    }
}

/// The scenario of `sim`, `run` and `soak`, and what the command line changes in
/// its network.
#[derive(Debug, Clone, Default, Args)]
pub struct ScenarioArgs {
    /// Scenario file (TOML); the paper's experiment when left out.
    pub scenario: Option<PathBuf>,
    /// Delay master -> slave T_m (s, or with a unit: 600ms), overriding the
    /// scenario's master -> slave network.
    #[arg(long, allow_negative_numbers = true, value_parser = delay_arg)]
    pub tm: Option<f64>,
    /// Delay slave -> master T_s (s, or with a unit: 600ms), overriding the
    /// scenario's slave -> master network.
    #[arg(long, allow_negative_numbers = true, value_parser = delay_arg)]
    pub ts: Option<f64>,
    /// Delay profile (library name or file) on both directions, replacing the
    /// scenario's network.
    #[arg(long)]
    pub profile: Option<String>,
    /// The watchdog's link timeout (ms): a side whose freshest remote sample is
    /// this far past its due time enters its safe state. Overrides `[safety]
    /// link_timeout_ms` (default 50).
    #[arg(long)]
    pub link_timeout_ms: Option<f64>,
}

impl ScenarioArgs {
    /// The network and watchdog overrides these flags give.
    pub fn overrides(&self) -> Overrides {
        Overrides {
            tm_s: self.tm,
            ts_s: self.ts,
            profile: self.profile.clone(),
            link_timeout_ms: self.link_timeout_ms,
            ..Overrides::default()
        }
    }
}

/// `teleop soak`.
#[derive(Debug, Args)]
pub struct SoakArgs {
    /// The scenario (its human input repeats with the scenario's duration as the
    /// period) and its network.
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// How long: a number with s, m or h (`30s`, `10m`, `1h`).
    #[arg(long, default_value = "10m")]
    pub duration: String,
    /// Tick rate (Hz), overriding the scenario.
    #[arg(long)]
    pub rate: Option<f64>,
    /// Instance name.
    #[arg(long, default_value = "soak")]
    pub instance: String,
    /// Output directory; a fresh one under runs/ when left out. A directory
    /// that is not empty is refused unless --force.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write into a non-empty --out directory (files of the same name are
    /// replaced; others stay).
    #[arg(long)]
    pub force: bool,
    /// Real-time setup.
    #[command(flatten)]
    pub rt: RtArgs,
    /// Afterwards, run cyclictest with the same period, policy and priority for
    /// the same duration and report Teleop's percentiles beside it as ratios.
    #[arg(long)]
    pub baseline: bool,
    /// The verdict's limit on each side's held ticks per million ticks: the soak
    /// fails (exit 1) above it, or when a sample was lost. Default: with
    /// --baseline, cyclictest's own rate of wake-ups late by a period in the
    /// same sitting; else 2000.
    #[arg(long)]
    pub max_missed_per_million: Option<f64>,
}

/// `teleop report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// A `teleop run`, `soak`, `sim` or `sweep` output directory. A run's CSVs
    /// and summary.json are written again from its logs (refused if they name
    /// two runs); a soak's soak.json, plots and soak.html (keeping the resource
    /// samples and baseline already in its soak.json); a simulation is run
    /// again from its sim.json and its copy of the scenario, and each file
    /// compared; a sweep's sweep.csv, sweep.json and figures are rebuilt from
    /// its points.
    pub dir: PathBuf,
}

/// Parses `30s`, `10m`, `1.5h` or a bare number of seconds.
pub fn parse_duration_s(text: &str) -> Result<f64, String> {
    match seconds(text) {
        Some(v) if v > 0.0 => Ok(v),
        _ => {
            Err(format!("--duration = {text:?}: allowed: a positive time with ms, s, m or h (30s, 10m, 1h)"))
        }
    }
}

/// A time on the command line: a number of seconds, or one with a unit (`600ms`,
/// `0.6s`, `1m`, `1h`); `None` if it is not one.
pub fn seconds(text: &str) -> Option<f64> {
    let t = text.trim();
    let (num, scale) = if let Some(n) = t.strip_suffix("ms") {
        (n, 1e-3)
    } else if let Some(n) = t.strip_suffix('s') {
        (n, 1.0)
    } else if let Some(n) = t.strip_suffix('m') {
        (n, 60.0)
    } else if let Some(n) = t.strip_suffix('h') {
        (n, 3600.0)
    } else {
        (t, 1.0)
    };
    num.trim().parse::<f64>().ok().filter(|v| v.is_finite()).map(|v| v * scale)
}

/// `--tm`/`--ts`: a delay in seconds or with a unit (`0.6`, `600ms`, `0.6s`);
/// its range is checked with the scenario's (`check_delay`).
fn delay_arg(text: &str) -> Result<f64, String> {
    seconds(text)
        .ok_or_else(|| format!("{text:?}: allowed: a delay in seconds or with a unit (0.6, 600ms, 0.6s)"))
}

/// `teleop process <master|slave|channel> --config DIR/process.json` (hidden).
#[derive(Debug, Args)]
pub struct ProcessCmd {
    /// Which process: master, slave, channel, or (across hosts) bridge.
    pub process: crate::part::Part,
    /// The configuration the launcher wrote into the run directory.
    #[arg(long)]
    pub config: PathBuf,
    /// A restart by the launcher (`on_fault = "hold"`): which one (1, 2, …).
    #[arg(long, requires = "epoch_ns")]
    pub restart: Option<u32>,
    /// With `--restart`: the running run's tick 0 (ns, CLOCK_MONOTONIC).
    #[arg(long, requires = "restart")]
    pub epoch_ns: Option<u64>,
}

/// `teleop sim`.
#[derive(Debug, Args)]
pub struct SimArgs {
    /// The scenario and its network.
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Controller on both sides: nftsm, ntsm, ftsm, pd, pdd, dff, or all (each of
    /// the six into its own sub-directory, with a comparison table).
    #[arg(long, default_value = "scenario")]
    pub controller: String,
    /// Output directory; a fresh one under runs/ when left out. A directory
    /// that is not empty is refused unless --force.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write into a non-empty --out directory (files of the same name are
    /// replaced; others stay).
    #[arg(long)]
    pub force: bool,
    /// No figures and no report.html (the CSVs and summary.json only).
    #[arg(long)]
    pub no_plots: bool,
    /// Also write each run as MCAP (`recording.mcap` beside its CSVs).
    #[arg(long)]
    pub mcap: bool,
}

/// `teleop paper`.
#[derive(Debug, Args)]
pub struct PaperArgs {
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Write into a non-empty --out directory.
    #[arg(long)]
    pub force: bool,
}

/// `teleop sweep SPEC.toml --out DIR`, or `teleop sweep merge --out DIR SHARD…`.
#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct SweepArgs {
    /// `merge`: join the shards of one sweep.
    #[command(subcommand)]
    pub cmd: Option<SweepCmd>,
    /// The sweep spec (TOML): `base`, `controllers`, `mode`, `profile`, `[axes]`
    /// (README "`teleop sweep`: where each controller stops working").
    pub spec: Option<PathBuf>,
    /// Output directory (refused if not empty, unless --force or --resume).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker threads (default: every core). The results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Also write each point's master.csv, slave.csv and summary.json under
    /// `DIR/traces/<index>/`.
    #[arg(long)]
    pub keep_traces: bool,
    /// Continue a killed sweep in DIR: points with results are not run again.
    #[arg(long)]
    pub resume: bool,
    /// Run only every N-th point, starting at I (`--shard 0/4`), for a batch
    /// scheduler; `teleop sweep merge` joins the shards.
    #[arg(long)]
    pub shard: Option<String>,
    /// The shard from the batch scheduler's task variables:
    /// `SLURM_ARRAY_TASK_ID`/`SLURM_ARRAY_TASK_COUNT`, a Kubernetes Indexed
    /// Job's `JOB_COMPLETION_INDEX` or PBS's `PBS_ARRAY_INDEX` (those two with
    /// --shards N).
    #[arg(long, conflicts_with = "shard")]
    pub shard_from_env: bool,
    /// How many shards (--slurm: the array's tasks, chosen from the spec's
    /// cost when left out; --shard-from-env: the count a scheduler does not
    /// give).
    #[arg(long)]
    pub shards: Option<usize>,
    /// Write a Slurm array job (`DIR/slurm/sweep.sbatch`, one task a shard,
    /// each resumable) and its merge (`merge.sbatch`, after the array) instead
    /// of running the points here.
    #[arg(long, conflicts_with_all = ["shard", "shard_from_env", "resume"])]
    pub slurm: bool,
    /// --slurm: the partition.
    #[arg(long, requires = "slurm")]
    pub partition: Option<String>,
    /// --slurm: each task's time limit (`[D-]HH:MM:SS`).
    #[arg(long, requires = "slurm", default_value = "01:00:00")]
    pub time: String,
    /// --slurm: each task's cores (its --threads).
    #[arg(long, requires = "slurm", default_value_t = 1)]
    pub cpus: usize,
    /// --slurm: submit both with sbatch and print their job ids.
    #[arg(long, requires = "slurm")]
    pub submit: bool,
    /// Write into a non-empty --out directory.
    #[arg(long)]
    pub force: bool,
    /// No figures and no sweep.html (sweep.csv and sweep.json only).
    #[arg(long)]
    pub no_plots: bool,
}

/// `teleop sweep merge`, `teleop sweep status`.
#[derive(Debug, Subcommand)]
pub enum SweepCmd {
    /// What each shard of a `--slurm` sweep has done (from its files: no
    /// scheduler needed), and the command that resubmits what is missing.
    Status {
        /// The `--slurm` sweep's directory.
        dir: PathBuf,
    },
    /// Joins the shards of one sweep (each a `--shard I/N` directory) into one.
    Merge {
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// The shards' directories.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Write into a non-empty --out directory.
        #[arg(long)]
        force: bool,
        /// No figures and no sweep.html.
        #[arg(long)]
        no_plots: bool,
    },
}

/// Which direction `teleop profile set` changes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SwapDirection {
    /// Master to slave.
    M2s,
    /// Slave to master.
    S2m,
    /// Both.
    Both,
}

/// `teleop profile …`.
#[derive(Debug, Subcommand)]
pub enum ProfileCmd {
    /// The library's profiles with their descriptions. The library is
    /// `$TELEOP_PROFILES` if set, else a `profiles` directory beside the binary
    /// (or the workspace's, for a binary in a cargo build tree), else the copy
    /// built into teleop; the first line says which.
    List,
    /// One profile: its file and what it means.
    Show {
        /// Library name or file.
        name: String,
    },
    /// Replaces a profile in a running channel; the old one stays if the new one
    /// is invalid. Samples already queued keep their release times.
    Set {
        /// The run's instance.
        #[arg(long, default_value = "default")]
        instance: String,
        /// Which direction.
        #[arg(long, value_enum, default_value = "both")]
        direction: SwapDirection,
        /// Library name or file.
        profile: String,
    },
    /// Turns the output of `ping` (or `ping -D`) into a trace CSV
    /// (t_s,delay_ms,lost; one-way delay = RTT/2) for a `[trace]` profile.
    FromPing {
        /// The saved ping output.
        file: PathBuf,
        /// ping's interval (-i), used when lines carry no -D timestamp (s).
        #[arg(long, default_value_t = 1.0)]
        interval: f64,
        /// Where to write the CSV (a new file; an existing one only with
        /// --force, never the input); stdout when left out.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Replace --out if it exists.
        #[arg(long)]
        force: bool,
    },
}

#[cfg(test)]
mod tests {
    use clap::CommandFactory;

    #[test]
    fn cli_is_well_formed() {
        super::Cli::command().debug_assert();
    }

    #[test]
    fn durations_take_seconds_minutes_and_hours() {
        assert_eq!(super::parse_duration_s("30s"), Ok(30.0));
        assert_eq!(super::parse_duration_s("10m"), Ok(600.0));
        assert_eq!(super::parse_duration_s("1.5h"), Ok(5400.0));
        assert_eq!(super::parse_duration_s("45"), Ok(45.0));
        for bad in ["", "m", "-3s", "0", "ten minutes"] {
            let e = super::parse_duration_s(bad).expect_err(bad);
            assert!(e.contains("--duration"), "{e}");
        }
    }
}
