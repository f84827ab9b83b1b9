//! The controller side, over Zenoh: the liveliness watch, and one query per step on a reused
//! `Querier`. The client itself lives in `vsj_zenoh::step`, shared with the `vsj_controller`
//! FMU's zenoh transport; sessions and their configuration come from `vsj_zenoh` too.

pub use vsj_zenoh::step::{Controller, LinkError, RefusalCode};
