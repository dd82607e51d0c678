"""Torque/speed statistics, motor and gear selection, the actuator catalogue."""
