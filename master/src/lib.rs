//! Teleop master process: its fixed-rate loop arrives with the three-process runtime
//! (issue 3). The tick it will run is `teleop_common::tick::Side::tick`.
