"""Vision: the person in front of the robot, their distance, height and approach."""
