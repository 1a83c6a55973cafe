"""Reproductions of the reference experiments of docs/reproduction.md (papers A and B)."""
