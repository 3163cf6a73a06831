//! The corpus of hand-made bad inputs under tests/bad-inputs, each with the exact error it must give.
