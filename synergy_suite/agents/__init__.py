"""The RL side: the Natural Policy Gradient agent (see DESIGN.md)."""
