"""Two Kinova JACO2 arms and a person's torso in MuJoCo, served as the arm driver."""
