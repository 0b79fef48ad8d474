//! Waiting on an iceoryx2 event with nanosecond precision.
//!
//! `Listener::timed_wait` in iceoryx2 0.10 waits on a unix datagram socket with
//! `SO_RCVTIMEO`, which the kernel rounds to whole jiffies (milliseconds): far too
//! coarse for a channel that must release within 200 µs of a deadline. This waits
//! on the listener's file descriptor with `ppoll` instead (an hrtimer, with the
//! thread's timer slack), then drains the listener without blocking.
//!
//! The listener is drained *before* sleeping too. iceoryx2's notifiers skip the
//! wake-up datagram while the listener's state says "notified"; with two
//! notifiers that state can be left set after the datagrams were consumed, and a
//! `ppoll` on the empty socket would then sleep through every later notification.
//! Draining first resets the state (iceoryx2's own waits do the same check before
//! blocking), so the next notification sends a datagram again.
#![allow(unsafe_code)]

use std::os::fd::BorrowedFd;
use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::ipc;
use iceoryx2_bb_posix::file_descriptor::FileDescriptorBased;
use nix::poll::{PollFd, PollFlags, ppoll};

use crate::clock::monotonic_ns;

/// A listener that can be waited on until an absolute deadline.
#[derive(Debug)]
pub struct EventWaiter {
    listener: Listener<ipc::Service>,
    fd: i32,
}

impl EventWaiter {
    /// Wraps a listener.
    pub fn new(listener: Listener<ipc::Service>) -> Self {
        // SAFETY: the descriptor is only polled, never closed or read, and it lives
        // as long as `listener`, which this struct owns.
        let fd = unsafe { listener.file_descriptor().native_handle() };
        Self { listener, fd }
    }

    /// Waits until a notification arrives or CLOCK_MONOTONIC reaches
    /// `deadline_ns`, then drains the listener. Returns true if notified.
    #[inline]
    pub fn wait_until(&self, deadline_ns: u64) -> bool {
        let now = monotonic_ns();
        self.wait_for(Duration::from_nanos(deadline_ns.saturating_sub(now)))
    }

    /// Waits at most `timeout` for a notification, then drains the listener.
    #[inline]
    pub fn wait_for(&self, timeout: Duration) -> bool {
        if matches!(self.listener.try_wait(|_| {}), Ok(n) if n > 0) {
            return true;
        }
        // SAFETY: `self.fd` is open for as long as `self.listener` lives (see `new`).
        let fd = unsafe { BorrowedFd::borrow_raw(self.fd) };
        let mut fds = [PollFd::new(fd, PollFlags::POLLIN)];
        let ts = nix::sys::time::TimeSpec::from_duration(timeout);
        let ready = matches!(ppoll(&mut fds, Some(ts), None), Ok(n) if n > 0);
        self.drain();
        ready
    }

    /// Consumes every pending notification without blocking.
    #[inline]
    pub fn drain(&self) {
        let _ = self.listener.try_wait(|_| {});
    }
}
