"""Control laws of §2 as pure numpy functions (no simulator)."""
