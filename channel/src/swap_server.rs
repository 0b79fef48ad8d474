//! The channel's control thread: serves `teleop profile set` over the instance's
//! request-response service, validates the requested profile (reading and
//! parsing the file here, never in the loop) and hands it to the loop. An invalid
//! profile is answered with its validation error and changes nothing.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use teleop_common::network::Profile;
use teleop_common::vocab::Direction;
use teleop_runtime::RuntimeError;
use teleop_runtime::ipc::Ipc;
use teleop_runtime::wire::ProfileResponse;

/// How often the control thread looks for requests.
const POLL: Duration = Duration::from_millis(10);

/// Starts the control thread (its own node: iceoryx2 ports are not `Send`).
pub fn spawn(
    instance: &str,
    mut swaps: rtrb::Producer<(Direction, Profile)>,
    stop: Arc<AtomicBool>,
) -> Result<JoinHandle<()>, RuntimeError> {
    let instance = instance.to_string();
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
                    let directions: Vec<Direction> = req.directions().collect();
                    let response = match Profile::load(&path) {
                        Ok(_) if directions.is_empty() => ProfileResponse::new(false, "no direction given"),
                        // Room for every direction's copy, or none is staged.
                        Ok(_) if swaps.slots() < directions.len() => {
                            ProfileResponse::new(false, "too many swaps in flight; try again")
                        }
                        Ok(p) => {
                            let name = p.name.clone();
                            // The copies are made here, not in the loop.
                            for d in &directions {
                                let _ = swaps.push((*d, p.clone()));
                            }
                            let names: Vec<&str> = directions.iter().map(|d| d.name()).collect();
                            tracing::info!(
                                profile = name.as_str(),
                                directions = names.join(",").as_str(),
                                "profile swap accepted"
                            );
                            ProfileResponse::new(
                                true,
                                &format!("profile {name} in force from the next sample"),
                            )
                        }
                        Err(e) => {
                            tracing::warn!("profile swap refused: {e}");
                            ProfileResponse::new(false, &e.to_string())
                        }
                    };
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
