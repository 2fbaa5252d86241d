"""The model lab's 3-link arm: its DH table, kinematics and workspace."""
