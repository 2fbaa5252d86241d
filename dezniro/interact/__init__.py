"""The interaction lab: DE NIRO's two 7-DOF arms on a table with bricks."""
