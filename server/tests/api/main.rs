//! The annotation API end to end through the router (`tower::ServiceExt::oneshot`), one behaviour
//! per test: auth, assignment, ratings, the reveal and its answers, bad input, imports, reports, invites,
//! crowd-platform participants.

#[path = "../common/mod.rs"]
mod common;

mod answers;
mod assignment;
mod attention;
mod auth;
mod bad_input;
mod batching;
mod consent;
mod dynamic;
mod imports;
mod invites;
mod operators;
mod participants;
mod payments;
mod quota;
mod ratings;
mod reports;
mod reveal;
