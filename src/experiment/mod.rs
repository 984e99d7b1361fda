//! The paper's experiment as commands: the evaluation protocol (`zoo eval --noise-scales`),
//! comparisons of arms (`zoo compare --spec`), their statistics and reports.

pub mod compare;
pub mod eval;
pub mod report;
pub mod slurm;
pub mod spec;
pub mod stats;
