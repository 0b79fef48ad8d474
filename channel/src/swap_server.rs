//! The channel's control thread: serves `teleop profile set` over the instance's
//! request-response service, validates the requested profile (reading and
//! parsing the file here, never in the loop) and hands it to the loop. An invalid
//! profile is answered with its validation error and changes nothing.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use std::io::Write;
use std::path::Path;

use teleop_common::network::{ConfiguredLink, Profile, SWAPS_FILE, SwapRecord};
use teleop_common::vocab::{Direction, PerDirection};
use teleop_runtime::RuntimeError;
use teleop_runtime::ipc::Ipc;
use teleop_runtime::wire::ProfileResponse;

/// How often the control thread looks for requests.
const POLL: Duration = Duration::from_millis(10);

/// The requested directions this channel delays, and a note naming those it
/// does not, saying where to ask instead (across two hosts each host's
/// channel delays the direction its host receives; the other is the other
/// host's). With none delayed here the request is refused with that note.
pub fn held_of(requested: &[Direction], held: &[Direction]) -> (Vec<Direction>, Option<String>) {
    let (here, elsewhere): (Vec<Direction>, Vec<Direction>) =
        requested.iter().partition(|d| held.contains(d));
    let names = |ds: &[Direction]| ds.iter().map(|d| d.name()).collect::<Vec<_>>().join(",");
    let note = (!elsewhere.is_empty()).then(|| {
        format!(
            "this host's channel delays {} only, the direction this host receives; {} is delayed by the other host's channel: set it there (teleop profile set --instance <that host's instance>)",
            names(held),
            names(&elsewhere)
        )
    });
    (here, note)
}

/// The room the channel's queues have, for refusing a swap they cannot hold.
#[derive(Debug, Clone, Copy)]
pub struct Room {
    /// Each direction's queue capacity (samples).
    pub capacities: PerDirection<usize>,
    /// The run's rate (Hz).
    pub rate_hz: f64,
}

impl Room {
    /// Why `p` cannot be swapped in on `directions`, if it cannot.
    pub fn refusal(&self, p: &Profile, directions: &[Direction]) -> Option<String> {
        // A live swap may use the second of reserve the queues were sized
        // with (`in_flight_need`): what it needs is its longest delay's worth.
        let need = crate::link::in_flight_need(p, self.rate_hz, -1.0);
        let d = directions.iter().copied().find(|d| need > self.capacities[*d])?;
        let copies = if p.duplicate > 0.0 { 2.0 } else { 1.0 };
        Some(format!(
            "profile {} holds up to {need} samples in flight (its longest delay {:.3} s at {} Hz), more than \
             the {} queue's {} sized at the start for this run's profiles; allowed: a profile whose longest delay \
             is at most {:.3} s. To use it, start the run with it or name it in [[channel.schedule]] (the queues \
             are sized for every scheduled profile)",
            p.name,
            p.max_delay_s(),
            self.rate_hz,
            d,
            self.capacities[d],
            ((self.capacities[d] as f64 - 64.0) / copies / self.rate_hz).max(0.0)
        ))
    }
}

/// Starts the control thread (its own node: iceoryx2 ports are not `Send`).
/// Every request, accepted or refused, is appended to `out/channel.swaps.jsonl`
/// (one [`SwapRecord`] per line) before it is answered; an accepted swap's id
/// reaches the loop with the profile and names it in the log's `Segment` entry.
///
/// `held` are the directions this channel delays: both on one host; across
/// two hosts, the one its host receives ([`held_of`] decides a request).
pub fn spawn(
    instance: &str,
    out: &Path,
    held: Vec<Direction>,
    room: Room,
    mut swaps: rtrb::Producer<(Direction, Profile, u64)>,
    stop: Arc<AtomicBool>,
) -> Result<JoinHandle<()>, RuntimeError> {
    let instance = instance.to_string();
    let record_path = out.join(SWAPS_FILE);
    let record = move |r: &SwapRecord| {
        let line = serde_json::to_string(r).unwrap_or_default();
        let written = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&record_path)
            .and_then(|mut f| writeln!(f, "{line}"));
        if let Err(e) = written {
            tracing::warn!("could not record the swap in {}: {e}", record_path.display());
        }
    };
    let (ready_tx, ready_rx) = std::sync::mpsc::channel::<Result<(), RuntimeError>>();
    let handle = std::thread::Builder::new()
        .name("profile-server".into())
        .spawn(move || {
            let server = match Ipc::new(&instance, "channel-control")
                .and_then(|ipc| Ok((ipc.profile_server()?, ipc)))
            {
                Ok(s) => {
                    let _ = ready_tx.send(Ok(()));
                    s
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                    return;
                }
            };
            let (server, _ipc) = server;
            while !stop.load(Ordering::Relaxed) {
                while let Ok(Some(active)) = server.receive() {
                    let req = *active.payload();
                    let path = req.path();
                    let requested: Vec<Direction> = req.directions().collect();
                    let (directions, not_here) = held_of(&requested, &held);
                    let id = teleop_runtime::clock::monotonic_ns();
                    let mut rec = SwapRecord {
                        id,
                        request: path.clone(),
                        directions: directions.iter().map(|d| d.name().to_string()).collect(),
                        profile: None,
                        description: None,
                        configured: None,
                        error: None,
                    };
                    let response = match Profile::load(&path) {
                        Ok(_) if directions.is_empty() => {
                            ProfileResponse::new(false, not_here.as_deref().unwrap_or("no direction given"))
                        }
                        // Room for every direction's copy, or none is staged.
                        Ok(_) if swaps.slots() < directions.len() => {
                            ProfileResponse::new(false, "too many swaps in flight; try again")
                        }
                        // The queues never grow in the loop: a profile that
                        // holds more in flight than they were sized for would
                        // lose samples, so it is refused.
                        Ok(p) if room.refusal(&p, &directions).is_some() => {
                            let why = room.refusal(&p, &directions).unwrap_or_default();
                            tracing::warn!("profile swap refused: {why}");
                            ProfileResponse::new(false, &why)
                        }
                        Ok(p) => {
                            let name = p.name.clone();
                            rec.profile = Some(name.clone());
                            rec.description = Some(p.description.clone());
                            rec.configured = Some(ConfiguredLink::of(&p));
                            record(&rec);
                            // The copies are made here, not in the loop.
                            for d in &directions {
                                let _ = swaps.push((*d, p.clone(), id));
                            }
                            let names: Vec<&str> = directions.iter().map(|d| d.name()).collect();
                            tracing::info!(
                                profile = name.as_str(),
                                directions = names.join(",").as_str(),
                                "profile swap accepted"
                            );
                            let note = not_here.as_ref().map_or_else(String::new, |n| format!(" ({n})"));
                            ProfileResponse::new(
                                true,
                                &format!(
                                    "profile {name} in force on {} from the next sample{note}",
                                    names.join(",")
                                ),
                            )
                        }
                        Err(e) => {
                            tracing::warn!("profile swap refused: {e}");
                            ProfileResponse::new(false, &e.to_string())
                        }
                    };
                    if response.accepted == 0 {
                        rec.error = Some(response.message());
                        record(&rec);
                    }
                    let _ = active.send_copy(response);
                }
                std::thread::sleep(POLL);
            }
        })
        .map_err(|source| RuntimeError::Io { what: "starting the profile server".into(), source })?;
    match ready_rx.recv() {
        Ok(Ok(())) => Ok(handle),
        Ok(Err(e)) => Err(e),
        Err(_) => Err(RuntimeError::ThreadDied("profile server")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const M2S: Direction = Direction::MasterToSlave;
    const S2M: Direction = Direction::SlaveToMaster;

    #[test]
    fn one_host_holds_every_direction_asked() {
        assert_eq!(held_of(&[M2S, S2M], &[M2S, S2M]), (vec![M2S, S2M], None));
        assert_eq!(held_of(&[S2M], &[M2S, S2M]), (vec![S2M], None));
    }

    #[test]
    fn a_host_changes_only_the_direction_it_receives_and_says_so() {
        // The slave host receives m2s: `--direction both` changes m2s and says
        // where s2m is.
        let (here, note) = held_of(&[M2S, S2M], &[M2S]);
        assert_eq!(here, vec![M2S]);
        let note = note.expect("a note on s2m");
        assert!(
            note.contains("delays m2s only") && note.contains("s2m is delayed by the other host"),
            "{note}"
        );
        // `--direction s2m` there changes nothing and is refused with the note.
        let (here, refusal) = held_of(&[S2M], &[M2S]);
        assert!(here.is_empty(), "{here:?}");
        let refusal = refusal.expect("a refusal naming s2m's host");
        assert!(refusal.contains("s2m is delayed by the other host's channel"), "{refusal}");
    }

    #[test]
    fn a_swap_the_queues_cannot_hold_is_refused_saying_how_much_they_hold() {
        // Queues sized for 100 ms and for 2 s (plus the second of reserve).
        let room = Room { capacities: PerDirection { m2s: 1164, s2m: 3064 }, rate_hz: 1000.0 };
        let short = Profile::constant("short", 0.1);
        // Within the reserve: 1 s fits a queue sized for 0.1 s + 1 s.
        assert_eq!(room.refusal(&Profile::constant("second", 1.0), &[M2S]), None);
        assert_eq!(room.refusal(&short, &[M2S]), None);
        let long = Profile::constant("long", 2.0);
        let why = room.refusal(&long, &[M2S, Direction::SlaveToMaster]).expect("refused");
        assert!(why.contains("profile long holds up to 2064 samples in flight"), "{why}");
        assert!(why.contains("more than the m2s queue's 1164"), "{why}");
        assert!(why.contains("at most 1.100 s"), "{why}");
        assert_eq!(room.refusal(&long, &[Direction::SlaveToMaster]), None);
    }
}
