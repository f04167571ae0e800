"""Inverse kinematics: batched damped least squares, seeds, closed-form UR5 branches."""
