"""Controllers: they read MjData and return a command; they never step physics."""
