"""The simulation core: model building, the one step loop, and its observers."""
