"""The 28-DoF AMP humanoid: constants (names, DoF order, limits, gains), MJCF builder and kinematics."""
