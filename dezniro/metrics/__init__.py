"""Did it work: metrics computed from the logged simulation state (step responses, manipulation contacts)."""
