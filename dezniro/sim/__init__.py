"""Who owns time: the episode (reset, step, done), the one run loop over it, the trajectory logger and the
video recorder."""
