"""The interface-aware model (paper sections IV-V): pure, typed Python/numpy, no Zenoh."""
