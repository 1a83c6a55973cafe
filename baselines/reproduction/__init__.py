"""Reproductions of the reference experiments of SPEC §6 (papers A and B)."""
