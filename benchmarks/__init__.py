"""Benchmarks of the compiled kernels (:mod:`repik.fast`) against Pinocchio loops."""
