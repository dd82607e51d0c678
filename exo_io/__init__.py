"""Files in and out of exo: importers (C3D, OpenSim, IMU CSV) and the subject from .osim."""
