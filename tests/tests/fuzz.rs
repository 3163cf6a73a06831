//! Seeded property tests (fuzzing) of the scene parser, the run-config parser and the HDF5 reader.
