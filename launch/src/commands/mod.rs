//! The commands of `teleop`, one file each: a function of its options that
//! calls the libraries (`teleop_record`, `teleop_viz`, and this crate's
//! `plan`, `supervise`, `results`, `simulate`, `soak`, `sweep`, `watch`). No
//! command imports another (`scripts/house-bounds.py` fails CI if one does):
//! what two commands share is a library's.

pub mod export;
pub mod foxglove;
pub mod iox2_config;
pub mod keys;
pub mod merge;
pub mod paper;
pub mod plant;
pub mod process;
pub mod profile;
pub mod report;
pub mod run;
pub mod sim;
pub mod soak;
pub mod sweep;
pub mod watch;
