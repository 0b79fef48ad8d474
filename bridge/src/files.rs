//! The end of a run across hosts: the slave host serves its logs on `files`
//! in chunks, the master host fetches them into `remote/`; and what each host
//! answers (`clock`, `start`, `ready`, `files`).

use super::*;

/// The end: the slave host serves its logs (its report written first) until
/// the master host fetched them; the master host fetches them into
/// `remote/` and says so.
pub(crate) fn hand_over_logs(
    session: &zenoh::Session,
    keys: &Keys,
    role: Role,
    shared: &Shared,
    out: &Path,
    report: &mut BridgeReport,
    stop: &StopFlag,
) -> Result<(), BridgeError> {
    if role == Role::Slave {
        // Complete before it is served: the master host fetches it too.
        write_report(report, out)?;
        shared.files_ready.store(true, Ordering::Release);
        let t0 = Instant::now();
        // Stopped here (Ctrl-C), a master host that does not start fetching
        // soon is gone: do not keep the user waiting for it.
        let gone =
            || stop.is_set() && !shared.fetching.load(Ordering::Acquire) && t0.elapsed() > FIRST_FETCH_WITHIN;
        while !shared.fetched.load(Ordering::Acquire) && t0.elapsed() < SERVE_FILES_FOR && !gone() {
            std::thread::sleep(Duration::from_millis(10));
        }
        if !shared.fetched.load(Ordering::Acquire) {
            tracing::warn!("the master host did not fetch this host's logs within {SERVE_FILES_FOR:?}");
        }
    }
    if role == Role::Master {
        match fetch_files(session, keys, &out.join(REMOTE_DIR)) {
            Ok(files) => report.fetched = files,
            Err(e) => {
                tracing::warn!("the slave host's logs were not fetched: {e}");
                report.fetch_error = Some(e.to_string());
            }
        }
        let _ = session.put(format!("{}/fetched", keys.files()), vec![1u8]).wait();
    }
    Ok(())
}

/// Declares what this host answers: the master host its `clock` and `start`,
/// the slave host its `ready` and `files` (and hears `files/fetched`).
pub(crate) fn serve(
    session: &zenoh::Session,
    keys: &Keys,
    role: Role,
    hello: &Hello,
    shared: &Arc<Shared>,
    out: &Path,
) -> Result<Vec<Box<dyn std::any::Any + Send>>, BridgeError> {
    let mut held: Vec<Box<dyn std::any::Any + Send>> = Vec::new();
    match role {
        Role::Master => {
            let clock = session
                .declare_queryable(keys.clock())
                .callback(|query| {
                    let t2 = monotonic_ns();
                    let mut bytes = Vec::with_capacity(24);
                    bytes.extend_from_slice(&t2.to_le_bytes());
                    let real = realtime_minus_monotonic_ns();
                    let t3 = monotonic_ns();
                    bytes.extend_from_slice(&t3.to_le_bytes());
                    bytes.extend_from_slice(&real.to_le_bytes());
                    answer(&query, Ok(bytes));
                })
                .wait()
                .map_err(z("serving the clock"))?;
            held.push(Box::new(clock));
            let (shared, hello) = (Arc::clone(shared), hello.clone());
            let start = session
                .declare_queryable(keys.start())
                .callback(move |query| {
                    let epoch_ns = shared.master_epoch_ns.load(Ordering::Acquire);
                    answer(
                        &query,
                        match epoch_ns {
                            0 => Err("not started yet".into()),
                            _ => Ok(serde_json::to_vec(&(Start { epoch_ns }, &hello)).unwrap_or_default()),
                        },
                    );
                })
                .wait()
                .map_err(z("serving the start"))?;
            held.push(Box::new(start));
        }
        Role::Slave => {
            let (s, hello) = (Arc::clone(shared), hello.clone());
            let ready = session
                .declare_queryable(keys.ready())
                .callback(move |query| {
                    let clock = *s.clock.lock().unwrap_or_else(|e| e.into_inner());
                    answer(
                        &query,
                        match clock.filter(|_| s.ready.load(Ordering::Acquire)) {
                            Some(clock) => Ok(serde_json::to_vec(&Ready { hello: hello.clone(), clock })
                                .unwrap_or_default()),
                            None => Err("not ready yet".into()),
                        },
                    );
                })
                .wait()
                .map_err(z("serving the readiness"))?;
            held.push(Box::new(ready));
            let (s, dir) = (Arc::clone(shared), out.to_path_buf());
            let files = session
                .declare_queryable(keys.files())
                .callback(move |query| {
                    s.fetching.store(true, Ordering::Release);
                    if !s.files_ready.load(Ordering::Acquire) {
                        answer(&query, Err("the run has not ended here yet".into()));
                        return;
                    }
                    let list = served_files(&dir);
                    let params = query.parameters();
                    answer(
                        &query,
                        match (params.get("name"), params.get("offset").map(str::parse::<u64>)) {
                            (None, _) => {
                                Ok(serde_json::to_vec(&FileList { files: list }).unwrap_or_default())
                            }
                            (Some(name), Some(Ok(offset))) if list.iter().any(|(n, _)| n == name) => {
                                file_chunk(&dir.join(name), offset)
                                    .map_err(|e| format!("reading {name}: {e}"))
                            }
                            (Some(name), _) => Err(format!("no file {name:?} served (or no offset=N)")),
                        },
                    );
                })
                .wait()
                .map_err(z("serving the logs"))?;
            held.push(Box::new(files));
            let s = Arc::clone(shared);
            let fetched = session
                .declare_subscriber(format!("{}/fetched", keys.files()))
                .callback(move |_| s.fetched.store(true, Ordering::Release))
                .wait()
                .map_err(z("hearing the fetch"))?;
            held.push(Box::new(fetched));
        }
    }
    Ok(held)
}

/// Answers a query: a reply, or an error reply with the reason.
pub(crate) fn answer(query: &zenoh::query::Query, body: Result<Vec<u8>, String>) {
    let _ = match body {
        Ok(bytes) => query.reply(query.key_expr().clone(), bytes).wait(),
        Err(why) => query.reply_err(why.into_bytes()).wait(),
    };
}

/// The logs travel in pieces of this size: every message of the low-latency
/// transport must fit in one batch (64 KiB).
pub const FILE_CHUNK_BYTES: u64 = 32 * 1024;

/// `path`'s bytes from `offset`, at most [`FILE_CHUNK_BYTES`].
pub(crate) fn file_chunk(path: &Path, offset: u64) -> std::io::Result<Vec<u8>> {
    use std::io::{Read, Seek, SeekFrom};
    let mut f = std::fs::File::open(path)?;
    f.seek(SeekFrom::Start(offset))?;
    let mut chunk = Vec::with_capacity(FILE_CHUNK_BYTES as usize);
    f.take(FILE_CHUNK_BYTES).read_to_end(&mut chunk)?;
    Ok(chunk)
}

/// The slave host's files the master host needs for the merged results: the
/// slave's and the channel's logs (restarts included), the channel's swaps and
/// the bridge's report.
pub fn served_files(dir: &Path) -> Vec<(String, u64)> {
    let mut files: Vec<(String, u64)> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let wanted = ((name.starts_with("slave.") || name.starts_with("channel."))
                && name.ends_with(".tlog"))
                || name == "channel.swaps.jsonl"
                || name == REPORT_FILE;
            let size = e.metadata().ok()?.len();
            wanted.then_some((name, size))
        })
        .collect();
    files.sort();
    files
}

/// Master host: fetches the slave host's [`served_files`] into `dir`.
pub(crate) fn fetch_files(
    session: &zenoh::Session,
    keys: &Keys,
    dir: &Path,
) -> Result<Vec<String>, BridgeError> {
    std::fs::create_dir_all(dir)
        .map_err(|source| BridgeError::Io { what: format!("creating {}", dir.display()), source })?;
    let never = StopFlag::manual();
    let Some(list) = ask::<FileList>(session, &keys.files(), Role::Slave, FETCH_FOR, &never)? else {
        return Ok(Vec::new());
    };
    let mut fetched = Vec::new();
    for (name, size) in list.files {
        let mut bytes = Vec::with_capacity(size as usize);
        while (bytes.len() as u64) < size {
            let selector = format!("{}?name={name};offset={}", keys.files(), bytes.len());
            let replies =
                session.get(selector.as_str()).timeout(FETCH_FOR).wait().map_err(z("fetching a log"))?;
            let reply = replies.recv().map_err(z("fetching a log"))?;
            let sample = reply.result().map_err(|e| BridgeError::Zenoh {
                what: format!("fetching {name}"),
                source: String::from_utf8_lossy(&e.payload().to_bytes()).into_owned().into(),
            })?;
            let chunk = sample.payload().to_bytes();
            if chunk.is_empty() {
                break;
            }
            bytes.extend_from_slice(&chunk);
        }
        if bytes.len() as u64 != size {
            return Err(BridgeError::Zenoh {
                what: format!("fetching {name}"),
                source: format!("{} bytes arrived, {size} listed", bytes.len()).into(),
            });
        }
        let path = dir.join(&name);
        std::fs::write(&path, &bytes)
            .map_err(|source| BridgeError::Io { what: format!("writing {}", path.display()), source })?;
        fetched.push(name);
    }
    Ok(fetched)
}
