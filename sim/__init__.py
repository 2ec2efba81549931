"""The world: aircraft plants (each a ``sim.plant.Plant``), and the truth about what they flew (separations, incursions).

Never imports ``controller``.
"""
