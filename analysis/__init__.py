"""Analyses of the cgpann toolkit: cross-validation, benchmarks, review and the paper's study."""
