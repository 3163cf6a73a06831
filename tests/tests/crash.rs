//! Crash safety: synth and train killed with SIGKILL at random points resume to identical results.
