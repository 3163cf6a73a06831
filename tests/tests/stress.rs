//! skysense stress: fusion under controlled ambiguity, robust fusion and the ambiguity score.
