"""The MAVLink endpoints that make each simulated aircraft look like ArduPlane, and the lockstep world.

Speaks MAVLink through ``mavlink``; steps the plants of ``sim``. Never imports ``controller``.
"""
