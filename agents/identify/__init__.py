"""The robot on the bench: excite it, record it, identify its hardware (docs/lab.md).

- `mocap`: the recorded log (time, spindle angles, vertebra poses), its table and its checks.
- `excite`: the spindle trajectory that makes the hardware identifiable, run on an env or written for a lab.
- `fit`: least squares over the statics at the held points: the hardware, its intervals, what is determined.
- `study`: the acceptance figures on N hidden robots.
"""
