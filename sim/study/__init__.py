"""The paper's two studies in simulation: ``huggiebot study elicitation`` and ``validation``.

The robot is the services' own pure cores driven in one process on one simulated clock
(``lockstep``): seeded, reproducible, faster than real time. ``people`` is who takes part,
``session`` plays one participant's hugs against the robot, ``elicitation`` and ``validation``
are the two studies, ``metrics`` and ``report`` what the validation study measures and says.
docs/study.md explains what the lockstep robot is and is not.
"""
