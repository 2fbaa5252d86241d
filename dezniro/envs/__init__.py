"""Every simulated scenario as a ``dm_env.Environment``, for learning libraries and policies stepped from
outside: ``dezniro.envs.load("brick-pass")``."""

from dezniro.envs.dm import EpisodeTask, episode_scenario, load, make, play_scripted

__all__ = ["EpisodeTask", "episode_scenario", "load", "make", "play_scripted"]
