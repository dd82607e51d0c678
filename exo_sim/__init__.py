"""Every synthetic trial (walk, sit-to-stand, sensor streams, forward simulation) and the
independent formulations that give their truth.
"""
