"""Reading and writing files other tools open: OpenSim storage exports."""
