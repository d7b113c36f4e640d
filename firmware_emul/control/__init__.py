"""Flight control: PID loops (attitude, altitude, position) and the plus-configuration mixer.

Data flow (every record is frozen and in MAVLink frames, NED earth / FRD body):
position -> lean angles -> attitude -> FRD torque demand -> mixer <- thrust <- altitude.
"""
