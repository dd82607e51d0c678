"""The streaming step classes of each stage (joint states, inverse dynamics, gait, sizing) that
the nodes and the offline path both drive, the offline driver, and the plate-free loads hook.
"""
