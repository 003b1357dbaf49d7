//! The index against its definition: core's brute-force `Library::decide`.

mod concurrency;
mod equivalence;
mod gen;
mod scale;
mod synth;
mod writes;
