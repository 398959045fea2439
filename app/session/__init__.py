"""A participant's session: the schedule, the trial state machine, the gauge, the windows and
their overlay, the simulated observer, and the data path (recording, identity, resume, lock,
runner). Nothing here is imported until a session needs it (see each module).
"""
