"""The MAVLink endpoints that make each simulated aircraft look like ArduPlane (issue 4).

Not built yet. Never imports ``controller``.
"""
