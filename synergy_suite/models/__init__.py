"""JAX synergy models: PointNet encoder, CNF decoder, regressor (see DESIGN.md)."""
