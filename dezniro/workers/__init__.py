"""Where many runs execute: a local process pool sized from the CPUs this process may use, or Ray tasks on a
cluster (``backends``). Tasks with rows (a gain table, a force table) and campaigns use them alike."""
