"""The planning lab: occupancy maps, C-space, and planners. Pure modules: no MuJoCo here."""
