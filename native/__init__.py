"""C compiled once per machine and kept: the NLP's generated code (``controller.native``) and the kinematic
plant's integrator (``sim.native_kinematics``). The standard library only; nothing here is needed to fly:
without a C compiler every user of it keeps its Python or casadi path, with the same numbers.
"""
