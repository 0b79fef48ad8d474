//! `teleop watch [--instance NAME]`: a live terminal monitor of a run. It
//! attaches as a tap (docs/WIRE.md; the launcher lists it and runs anyway),
//! waits for a run of the instance to start, shows per side the joint
//! positions, errors and torques as sparklines, the safety state, the publish
//! latency p99 and the unpublished ticks, and per direction the achieved
//! delays and the samples missing; it says when the run ended and waits for
//! the next. Keys: `p` pauses the display (the tap keeps reading), `q` or Esc
//! quits. `--headless` prints text frames instead (logs, tests).

use std::io::Write;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Result, anyhow, bail};
use ratatui::Frame;
use ratatui::layout::{Constraint, Direction as Axis, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Paragraph, Sparkline, Wrap};
use teleop_common::vocab::Direction;
use teleop_runtime::ipc::live_nodes;
use teleop_runtime::tap::Tap;
use teleop_runtime::wire::check_instance;

use crate::cli::WatchArgs;
use crate::live::{LiveState, SideView};

/// What the monitor shows besides the run.
#[derive(Debug, Clone)]
pub struct View {
    /// The instance watched.
    pub instance: String,
    /// Seconds of history drawn.
    pub window_s: f64,
    /// The display is frozen.
    pub paused: bool,
}

/// Where the run is.
fn phase(st: &LiveState) -> String {
    if st.ended() {
        let how = |x: Option<bool>| match x {
            Some(true) => "done",
            Some(false) => "stopped",
            None => "-",
        };
        format!(
            "the run ended at t = {:.3} s (master {}, slave {}); waiting for the next",
            st.now_s().unwrap_or(0.0),
            how(st.ended[0]),
            how(st.ended[1])
        )
    } else if st.started() {
        format!("running, t = {:.3} s", st.now_s().unwrap_or(0.0))
    } else {
        "waiting for a run to start".into()
    }
}

fn state_color(state: &str) -> Color {
    match state {
        "tracking" => Color::Green,
        "link_lost" => Color::Yellow,
        "faulted" => Color::Red,
        _ => Color::Gray,
    }
}

/// `values` bucketed to `width` points (each the bucket's last value),
/// scaled to 0..=100 over their range; NaN draws as 0.
fn spark(values: &[f64], width: usize) -> (Vec<u64>, Option<(f64, f64)>) {
    let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    let (Some(lo), Some(hi)) =
        (finite.iter().copied().reduce(f64::min), finite.iter().copied().reduce(f64::max))
    else {
        return (vec![], None);
    };
    let width = width.max(1);
    let per = values.len().div_ceil(width).max(1);
    let span = if hi > lo { hi - lo } else { 1.0 };
    let points = values
        .chunks(per)
        .map(|c| {
            let v = c[c.len() - 1];
            if v.is_finite() { 1 + ((v - lo) / span * 99.0).round() as u64 } else { 0 }
        })
        .collect();
    (points, Some((lo, hi)))
}

/// A side's series in the window: `(label, unit, values)`.
fn side_series(side: &SideView, now: f64, window_s: f64) -> Vec<(String, &'static str, Vec<f64>)> {
    let recent: Vec<_> = side.history.iter().filter(|h| h.0 >= now - window_s).collect();
    let mut out = Vec::new();
    for j in 0..2 {
        out.push((format!("q{}", j + 1), "rad", recent.iter().map(|h| h.1[j]).collect()));
    }
    for j in 0..2 {
        out.push((format!("e{}", j + 1), "rad", recent.iter().map(|h| h.2[j]).collect()));
    }
    for j in 0..2 {
        out.push((format!("tau{}", j + 1), "N m", recent.iter().map(|h| h.3[j]).collect()));
    }
    out
}

fn side_summary(side: &SideView) -> String {
    format!(
        "publish p99 {} | unpublished ticks {} | max|e| {}",
        side.publish_latency_p99_us().map_or("-".into(), |x| format!("{x:.0} µs")),
        side.unpublished,
        side.max_abs_error().map_or("-".into(), |e| format!("{e:.4} rad"))
    )
}

fn direction_summary(st: &LiveState, d: Direction) -> String {
    let v = st.direction(d);
    let profile = st.profiles[d as usize].clone().unwrap_or_else(|| "-".into());
    format!(
        "{}: delay {} (p99 {}) | released {} | missing {} | profile {profile}",
        d.name(),
        v.delay_ms().map_or("-".into(), |x| format!("{x:.1} ms")),
        v.delay_p99_ms().map_or("-".into(), |x| format!("{x:.1} ms")),
        v.released,
        v.missing
    )
}

/// Draws one frame.
pub fn draw(frame: &mut Frame, st: &LiveState, view: &View) {
    let [head, body, chan, keys] = Layout::default()
        .direction(Axis::Vertical)
        .constraints([
            Constraint::Length(4),
            Constraint::Min(10),
            Constraint::Length(8),
            Constraint::Length(1),
        ])
        .areas(frame.area());
    let title =
        format!("teleop watch — instance {}{}", view.instance, if view.paused { " — PAUSED" } else { "" });
    frame.render_widget(
        Paragraph::new(phase(st))
            .wrap(Wrap { trim: true })
            .block(Block::default().borders(Borders::ALL).title(title)),
        head,
    );
    let [left, right] = Layout::default()
        .direction(Axis::Horizontal)
        .constraints([Constraint::Percentage(50), Constraint::Percentage(50)])
        .areas(body);
    let now = st.now_s().unwrap_or(0.0);
    for (name, side, area) in [("master", &st.master, left), ("slave", &st.slave, right)] {
        draw_side(frame, name, side_state(st, name), side, area, now, view.window_s);
    }
    let block = Block::default().borders(Borders::ALL).title("channel: achieved delay");
    let inner = block.inner(chan);
    frame.render_widget(block, chan);
    let rows = Layout::default()
        .direction(Axis::Vertical)
        // Each direction's line wraps on a narrow terminal (80 columns) instead
        // of losing its last values.
        .constraints([
            Constraint::Length(2),
            Constraint::Length(1),
            Constraint::Length(2),
            Constraint::Length(1),
        ])
        .split(inner);
    for (i, d) in Direction::ALL.into_iter().enumerate() {
        frame.render_widget(Paragraph::new(direction_summary(st, d)).wrap(Wrap { trim: true }), rows[2 * i]);
        let delays: Vec<f64> =
            st.direction(d).delays.iter().filter(|x| x.0 >= now - view.window_s).map(|x| x.1).collect();
        let (points, _) = spark(&delays, rows[2 * i + 1].width as usize);
        frame.render_widget(
            Sparkline::default().data(&points).style(Style::default().fg(Color::Cyan)),
            rows[2 * i + 1],
        );
    }
    frame.render_widget(Paragraph::new("p pause/resume · q quit"), keys);
}

fn draw_side(
    frame: &mut Frame,
    name: &str,
    state: &'static str,
    side: &SideView,
    area: Rect,
    now: f64,
    window_s: f64,
) {
    let block = Block::default().borders(Borders::ALL).title(Line::from(vec![
        Span::styled(format!("{name}: "), Style::default().add_modifier(Modifier::BOLD)),
        Span::styled(state, Style::default().fg(state_color(state)).add_modifier(Modifier::BOLD)),
    ]));
    let inner = block.inner(area);
    frame.render_widget(block, area);
    let series = side_series(side, now, window_s);
    // The summary wraps onto a second line in a half-width panel.
    let mut constraints = vec![Constraint::Length(2)];
    constraints.extend(series.iter().map(|_| Constraint::Ratio(1, series.len() as u32)));
    let rows = Layout::default().direction(Axis::Vertical).constraints(constraints).split(inner);
    frame.render_widget(Paragraph::new(side_summary(side)).wrap(Wrap { trim: true }), rows[0]);
    for (i, (label, unit, values)) in series.iter().enumerate() {
        let area = rows[i + 1];
        let [text, line] = Layout::default()
            .direction(Axis::Horizontal)
            .constraints([Constraint::Length(22), Constraint::Min(4)])
            .areas(area);
        let (points, range) = spark(values, line.width as usize);
        let last = values.last().copied().filter(|v| v.is_finite());
        let caption = match (last, range) {
            (Some(v), Some((lo, hi))) => format!("{label} {v:+.4} {unit}\n[{lo:+.3}, {hi:+.3}]"),
            _ => format!("{label} -"),
        };
        frame.render_widget(Paragraph::new(caption), text);
        frame
            .render_widget(Sparkline::default().data(&points).style(Style::default().fg(Color::Green)), line);
    }
}

/// A side's state as shown: its last sample's, or how it ended once it did
/// (a side that said DONE is no longer "tracking").
fn side_state(st: &LiveState, name: &str) -> &'static str {
    let (i, side) = if name == "master" { (0, &st.master) } else { (1, &st.slave) };
    match st.ended[i] {
        Some(true) => "done",
        Some(false) => "stopped",
        None => side.state(),
    }
}

/// A text frame (headless mode).
pub fn text_frame(st: &LiveState, view: &View) -> String {
    let mut out = format!("teleop watch — instance {} — {}\n", view.instance, phase(st));
    for (name, side) in [("master", &st.master), ("slave", &st.slave)] {
        let q = side.latest.map_or("-".into(), |s| format!("({:+.4}, {:+.4})", s.q[0], s.q[1]));
        let tau = side.latest.map_or("-".into(), |s| format!("({:+.3}, {:+.3})", s.tau[0], s.tau[1]));
        out += &format!(
            "{name:<6} {:<9} q {q} rad | tau {tau} N m | {}\n",
            side_state(st, name),
            side_summary(side)
        );
    }
    for d in Direction::ALL {
        out += &format!("{}\n", direction_summary(st, d));
    }
    out
}

fn check_args(args: &WatchArgs) -> Result<()> {
    check_instance(&args.instance).map_err(|e| anyhow!(e))?;
    if !(args.window_s.is_finite() && args.window_s > 0.0 && args.window_s <= 600.0) {
        bail!("--window-s = {}: allowed: more than 0 and at most 600 s", args.window_s);
    }
    if !(args.every.is_finite() && args.every >= 0.05) {
        bail!("--every = {}: allowed: at least 0.05 s", args.every);
    }
    if !(args.timeout_s.is_finite() && args.timeout_s >= 0.0) {
        bail!("--timeout-s = {}: allowed: 0 (wait forever) or more", args.timeout_s);
    }
    Ok(())
}

/// `teleop watch`.
pub fn run(args: &WatchArgs) -> Result<ExitCode> {
    check_args(args)?;
    if !args.headless && !std::io::IsTerminal::is_terminal(&std::io::stdout()) {
        bail!(
            "teleop watch draws on a terminal, and stdout is not one; allowed: a terminal, or --headless \
             for text frames (logs, pipes, tests)"
        );
    }
    let mut tap = Tap::new(&args.instance, "tap.watch")?;
    let view = View { instance: args.instance.clone(), window_s: args.window_s, paused: false };
    if args.headless { headless(&mut tap, args, view) } else { interactive(&mut tap, args, view) }
}

fn poll(tap: &mut Tap, st: &mut LiveState) -> Result<()> {
    tap.attach()?;
    tap.poll(|seen| st.observe(seen))?;
    Ok(())
}

/// How often a headless watch looks whether the run's processes still live.
const DEAD_CHECK: Duration = Duration::from_millis(500);

fn headless(tap: &mut Tap, args: &WatchArgs, view: View) -> Result<ExitCode> {
    let mut st = LiveState::default();
    let t0 = Instant::now();
    let mut last: Option<Instant> = None;
    let mut gone: Option<Instant> = None;
    let mut out = std::io::stdout();
    loop {
        poll(tap, &mut st)?;
        if !st.started() && args.timeout_s > 0.0 && t0.elapsed().as_secs_f64() > args.timeout_s {
            bail!("instance {:?}: no run started within {} s (--timeout-s)", args.instance, args.timeout_s);
        }
        if st.ended() {
            poll(tap, &mut st)?;
            let _ = write!(out, "{}", text_frame(&st, &view));
            let _ = out.flush();
            return Ok(ExitCode::SUCCESS);
        }
        // A run whose processes are all gone without ending (SIGKILL) ends
        // the watch within a second, saying so.
        if st.started() && gone.is_none_or(|g: Instant| g.elapsed() >= DEAD_CHECK) {
            gone = Some(Instant::now());
            let teleop_alive = live_nodes(&args.instance).map_or(true, |n| n.iter().any(|n| n.is_teleop()));
            if !teleop_alive {
                poll(tap, &mut st)?;
                let _ = write!(out, "{}", text_frame(&st, &view));
                let _ = out.flush();
                bail!(
                    "instance {:?}: the run's processes are gone without ending the run (killed?) at t = {:.3} s; \
                     teleop report DIR rebuilds its results",
                    args.instance,
                    st.now_s().unwrap_or(0.0)
                );
            }
        }
        if st.started() && last.is_none_or(|l| l.elapsed().as_secs_f64() >= args.every) {
            last = Some(Instant::now());
            let _ = write!(out, "{}", text_frame(&st, &view));
            let _ = out.flush();
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn interactive(tap: &mut Tap, args: &WatchArgs, mut view: View) -> Result<ExitCode> {
    use ratatui::crossterm::event::{self, Event, KeyCode, KeyEventKind};
    let mut terminal = ratatui::init();
    let result = (|| -> Result<()> {
        let mut st = LiveState::default();
        let mut shown = st.clone();
        let t0 = Instant::now();
        loop {
            poll(tap, &mut st)?;
            if !st.started() && args.timeout_s > 0.0 && t0.elapsed().as_secs_f64() > args.timeout_s {
                bail!(
                    "instance {:?}: no run started within {} s (--timeout-s)",
                    args.instance,
                    args.timeout_s
                );
            }
            if !view.paused {
                shown = st.clone();
            }
            terminal.draw(|f| draw(f, &shown, &view))?;
            if event::poll(Duration::from_millis(100))?
                && let Event::Key(k) = event::read()?
                && k.kind == KeyEventKind::Press
            {
                match k.code {
                    KeyCode::Char('q') | KeyCode::Esc => return Ok(()),
                    KeyCode::Char('p') => view.paused = !view.paused,
                    _ => {}
                }
            }
        }
    })();
    ratatui::restore();
    result.map(|()| ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;
    use teleop_runtime::tap::{Seen, Stream};
    use teleop_runtime::wire::{Control, Status, WireSample};

    fn feed(st: &mut LiveState, ticks: u64, link_lost_from: u64) {
        st.observe(Seen::Control(Control { command: Control::START, reserved: 0, epoch_ns: 0 }));
        for k in 0..ticks {
            let tick = k * 1_000_000;
            let s = |q: f64, state: u32, release: u64| WireSample {
                seq: k,
                tick_mono_ns: tick,
                publish_ns: tick + 30_000,
                release_ns: release,
                due_ns: 0,
                state,
                flags: 0,
                q: [q, -q],
                qd: [0.0; 2],
                qdd: [0.0; 2],
                tau: [2.0 * q, 1.0],
            };
            let slave_state = if k >= link_lost_from { 1 } else { 0 };
            st.observe(Seen::Sample(Stream::MasterOut, s((k as f64 * 0.01).sin(), 0, 0)));
            st.observe(Seen::Sample(Stream::SlaveOut, s((k as f64 * 0.01).cos(), slave_state, 0)));
            st.observe(Seen::Sample(Stream::ToSlave, s(0.1, 0, tick + 600_000_000)));
            st.observe(Seen::Sample(Stream::ToMaster, s(0.2, 0, tick + 400_000_000)));
        }
    }

    fn screen(st: &LiveState, paused: bool) -> String {
        screen_of(st, paused, 140, 40)
    }

    fn screen_of(st: &LiveState, paused: bool, width: u16, height: u16) -> String {
        let mut term = Terminal::new(TestBackend::new(width, height)).expect("terminal");
        let view = View { instance: "demo".into(), window_s: 5.0, paused };
        term.draw(|f| draw(f, st, &view)).expect("draw");
        let buf = term.backend().buffer().clone();
        (0..buf.area.height)
            .map(|y| (0..buf.area.width).map(|x| buf[(x, y)].symbol().to_string()).collect::<String>() + "\n")
            .collect()
    }

    #[test]
    fn the_monitor_draws_both_sides_the_channel_and_the_phase() {
        let mut st = LiveState::default();
        assert!(screen(&st, false).contains("waiting for a run to start"));
        feed(&mut st, 3000, 2500);
        let s = screen(&st, true);
        for want in [
            "instance demo — PAUSED",
            "running, t = 2.999 s",
            "master: tracking",
            "slave: link_lost",
            "q1 ",
            "e2 ",
            "tau1 ",
            "publish p99 30 µs",
            "m2s: delay 600.0 ms",
            "s2m: delay 400.0 ms",
            "p pause/resume",
        ] {
            assert!(s.contains(want), "{want:?} missing from\n{s}");
        }
        // Sparklines drew something (block characters).
        assert!(s.chars().any(|c| ('▁'..='█').contains(&c)), "{s}");
        st.observe(Seen::Status(Status { process: 1, state: Status::DONE, pid: 1 }));
        st.observe(Seen::Status(Status { process: 2, state: Status::DONE, pid: 2 }));
        let s = screen(&st, false);
        assert!(s.contains("the run ended at t = 2.999 s (master done, slave done)"), "{s}");
        let text = text_frame(&st, &View { instance: "demo".into(), window_s: 5.0, paused: false });
        // Ended, a side says how it ended, not the state of its last sample.
        assert!(text.contains("slave  done") && text.contains("m2s: delay 600.0 ms"), "{text}");
    }

    #[test]
    fn an_80_by_24_terminal_shows_every_value() {
        let mut st = LiveState::default();
        feed(&mut st, 3000, 2500);
        let p = teleop_runtime::wire::ProfileState::new((0, "lan"), (0, "paper"));
        st.observe(Seen::Profiles(p));
        let s = screen_of(&st, false, 80, 24);
        // Wrapped, not cut: the last values of each summary are on screen.
        for want in ["unpublished", "max|e|", "missing", "profile", "lan", "paper", "released"] {
            assert!(s.contains(want), "{want:?} missing at 80x24:\n{s}");
        }
    }

    #[test]
    fn a_profiles_announcement_before_the_start_is_kept() {
        let mut st = LiveState::default();
        let p = teleop_runtime::wire::ProfileState::new((0, "lan"), (0, "paper"));
        st.observe(Seen::Profiles(p));
        st.observe(Seen::Control(Control { command: Control::START, reserved: 0, epoch_ns: 0 }));
        assert_eq!(st.profiles[0].as_deref(), Some("lan (from tick 0)"));
        assert_eq!(st.profiles[1].as_deref(), Some("paper (from tick 0)"));
    }

    #[test]
    fn sparklines_scale_and_bucket() {
        let (p, r) = spark(&[0.0, 1.0, 2.0, 3.0], 2);
        assert_eq!(p, vec![34, 100]);
        assert_eq!(r, Some((0.0, 3.0)));
        assert_eq!(spark(&[f64::NAN], 4).0, Vec::<u64>::new());
    }
}
