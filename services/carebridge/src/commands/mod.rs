//! The `carebridge` commands, each with its arguments beside its code (the benches are in
//! `bench`, the demo in `demo`).

pub mod admin;
pub mod eval;
pub mod method;
pub mod migrate;
pub mod robot;
pub mod serve;
pub mod train;
