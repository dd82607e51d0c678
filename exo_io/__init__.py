"""Files in and out of exo: bags (array read/write, crash-safe mcap, recovery), the config and
its schema, importers (C3D, OpenSim, IMU CSV, OpenSense), exporters (OpenSim .sto/.mot) and
the subject from an .osim model.
"""
