"""What every part of the system agrees on: the mission plan, the common frame and the physics.

The reference point, formation slots and obstacles: a real formation uploads the same mission
plan to every aircraft and to the simulator. Also the geodetic origin of the common frame,
the seeded network delays, gravity and angle wrapping (``physics``), and ``SettingError``,
the error every parameter dataclass raises. Every other package may import it; it imports
none of them (numpy only).
"""
