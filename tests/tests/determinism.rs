//! Determinism: the same seed gives the same corpus bytes and training curve with 1 and 2 threads.
