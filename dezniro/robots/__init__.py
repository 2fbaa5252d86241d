"""Robots built from parts with MjSpec: the 3-link arm, and DE NIRO (base, torso, two arms, grippers) with
its actuator sets."""
