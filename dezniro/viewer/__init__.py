"""Watching runs: live in a viewer as they happen (``LiveView``, an episode observer), or replayed from a run
folder's log (``replay``). ``screen`` is where they are shown: MuJoCo's window, or Studio's web viewer."""
