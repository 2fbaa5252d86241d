"""Every simulated scenario as a ``dm_env.Environment``, for learning libraries and policies stepped from
outside: ``dezniro.envs.load("brick-pass")``; and, where Gymnasium is installed (``pip install
'dezniro[gym]'``), as a Gymnasium environment: importing this package registers ``dezniro/<scenario>-v0``
(``dezniro.envs.gym``)."""

import importlib.util

from dezniro.envs.dm import EpisodeTask, episode_scenario, load, make, play_scripted

if importlib.util.find_spec("gymnasium") is not None:  # the optional extra: registered only where it is there
    from dezniro.envs import gym as _gym

    _gym.register_all()

__all__ = ["EpisodeTask", "episode_scenario", "load", "make", "play_scripted"]
